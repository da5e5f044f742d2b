"""Training speed of the main job: MAGAISIL on Task I with the simulated trainer, `make train`'s config.

    python benchmarks/train_speed.py                 # 1000 episodes, 1 seed then a batch of 10 seeds
    python benchmarks/train_speed.py --episodes 300 --seeds 1 --profile 25
    python benchmarks/train_speed.py --episodes 100 --seeds 10 --paths exact,fast,exact,fast  # alternated

Prints wall time, env steps/s, frames, episodes, where the time went (collection, discriminator, reward
relabel, PPO, episode bookkeeping, judge + pool, plots, checkpoints, MLflow writes, setup, final plots) and
the peak RSS. The loop reports its own phases as ``time/<phase>_s`` metrics; checkpoints, MLflow writes and
setup are timed here by wrapping the methods. MLflow and the run directory live in a temporary folder, so
the repository's outputs/ stays untouched. It measures, it never asserts: the target is 1000 episodes in
under 5 minutes on a 2-core CPU, and the load average is printed because other processes skew the numbers.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import functools
import io
import os
import pstats
import resource
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir

REPO = Path(__file__).resolve().parents[1]
MAKE_TRAIN = ["task=task1", "algo=magaisil", "demos=suboptimal", "trainer=simulated", "seed=0"]
LOOP_PHASES = ("collect", "discriminator", "relabel", "ppo", "episodes", "judge_pool", "plots")


def timed(owner: Any, name: str, totals: dict[str, float], key: str) -> None:
    """Replace ``owner.name`` by a wrapper adding its wall time to ``totals[key]``."""
    fn: Callable = getattr(owner, name)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            totals[key] += time.perf_counter() - t

    setattr(owner, name, wrapper)


def counted(owner: Any, name: str, counts: dict[str, int], key: str) -> None:
    fn: Callable = getattr(owner, name)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        counts[key] += 1
        return fn(*args, **kwargs)

    setattr(owner, name, wrapper)


@contextlib.contextmanager
def main_job(overrides: list[str]) -> Iterator[Any]:
    """``make train``'s config with ``overrides``, its run dir and MLflow store in a temporary folder that is
    the working directory while this is open (MLflow's artifact root, outputs/mlartifacts, is relative to
    it), so the repository's outputs/ stays untouched."""
    from magaisil.cli import quiet_libraries
    from magaisil.train import CONF_DIR

    quiet_libraries(False, ("torchrl", "mlflow"))  # as the app: their INFO lines are not measurements
    cwd = Path.cwd()
    with tempfile.TemporaryDirectory(prefix="magaisil-bench-") as tmp:
        os.chdir(tmp)
        try:
            with initialize_config_dir(CONF_DIR, version_base="1.3"):
                cfg = compose(
                    "train",
                    overrides=[
                        *MAKE_TRAIN,
                        f"run_dir={tmp}/run",
                        f"mlflow.tracking_uri=sqlite:///{tmp}/mlflow.db",
                        "progress=false",
                        *overrides,
                    ],
                )
            yield cfg
        finally:
            os.chdir(cwd)


def run(episodes: int, overrides: list[str], profile: int) -> dict[str, float]:
    import torch

    from magaisil.algorithms.base import Algorithm
    from magaisil.rundir import seed_configs
    from magaisil.training.loop import TrainingLoop
    from magaisil.training.seedrun import SeedRun
    from magaisil.training.tracking import Tracker

    totals: dict[str, float] = defaultdict(float)
    counts: dict[str, int] = defaultdict(int)
    phase_sums: dict[str, float] = defaultdict(float)
    log_metrics = Tracker.log_metrics

    def log_and_sum(self, rows):
        for _, m in rows:
            for p in LOOP_PHASES:
                phase_sums[p] += m.get(f"time/{p}_s", 0.0)
            counts["ppo_minibatches"] += int(m.get("ppo/updates", 0))
            counts["mlflow_metrics"] += len(m)
        t = time.perf_counter()
        log_metrics(self, rows)
        totals["mlflow_metrics"] += time.perf_counter() - t

    Tracker.log_metrics = log_and_sum  # type: ignore[method-assign]
    timed(SeedRun, "checkpoint", totals, "checkpoint")
    timed(TrainingLoop, "_finish", totals, "finish")
    timed(Tracker, "__init__", totals, "mlflow_open")
    timed(Algorithm, "warm_start", totals, "warm_start")

    load_before = os.getloadavg()
    with main_job([f"episodes={episodes}", *overrides]) as cfg:
        t0 = time.perf_counter()
        loop = TrainingLoop(seed_configs(cfg))
        setup_s = time.perf_counter() - t0
        counted(loop.algorithm.disc_optimizer, "step", counts, "disc_steps")
        counted(loop.algorithm.bc_optimizer, "step", counts, "bc_steps")  # after the warm start
        profiler = cProfile.Profile() if profile else None
        t1 = time.perf_counter()
        if profiler:
            profiler.enable()
        results = loop.run()  # one per seed (seeds=[...] among the overrides trains a batch)
        if profiler:
            profiler.disable()
        run_s = time.perf_counter() - t1
    load_after = os.getloadavg()
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    n_seeds = len(results)
    for key in phase_sums:  # every seed's MLflow rows carry the batch's (shared) phase times
        phase_sums[key] /= n_seeds
    checkpoint_only = totals["checkpoint"] - totals["mlflow_metrics"]
    split = {
        "collection (env + policy)": phase_sums["collect"],
        "discriminator updates": phase_sums["discriminator"],
        "reward relabel": phase_sums["relabel"],
        "PPO (GAE + updates)": phase_sums["ppo"],
        "episode bookkeeping": phase_sums["episodes"],
        "judge + pool": phase_sums["judge_pool"],
        "trajectory plots": phase_sums["plots"],
        "checkpoints (+ env reset)": checkpoint_only,
        "MLflow metric writes": totals["mlflow_metrics"],
        "final plots + artifacts": totals["finish"],
    }
    other = run_s - sum(split.values())
    frames, eps = sum(r["frames"] for r in results), sum(r["episodes"] for r in results)
    batches, result = max(r["batches"] for r in results), results[0]
    print(f"MAGAISIL Task I, {' '.join(MAKE_TRAIN)} {' '.join(overrides)} ({n_seeds} seed(s))")
    print(
        f"  config: num_envs={cfg.num_envs} rollout_steps={cfg.rollout_steps} "
        f"torch_threads={cfg.torch_threads} device={cfg.device} "
        f"bc_warmstart_steps={cfg.algo.bc_warmstart_steps}; torch threads: {torch.get_num_threads()}"
    )
    print(
        f"  load average (1 min) before/after: {load_before[0]:.2f} / {load_after[0]:.2f} "
        f"on {os.cpu_count()} CPUs"
    )
    print(
        f"  status {result['status']}: {eps} episodes, {batches} batches, {frames} frames "
        f"(mean episode length {frames / max(eps, 1):.1f} incl. steps cut by checkpoint resets)"
    )
    print(
        f"  wall time: training loop {run_s:.1f} s + setup {setup_s:.1f} s = {run_s + setup_s:.1f} s; "
        f"setup: MLflow store {totals['mlflow_open']:.1f} s, BC warm start {totals['warm_start']:.1f} s "
        f"({cfg.algo.bc_warmstart_steps} steps)"
    )
    collect_sps = frames / max(phase_sums["collect"], 1e-9)
    print(
        f"  throughput: {frames / run_s:.0f} env steps/s overall, {collect_sps:.0f} env steps/s in "
        f"collection, {eps / run_s * 60:.0f} episodes/min"
    )
    print(f"  projected 1000 episodes: {1000 / max(eps, 1) * run_s + setup_s:.0f} s (target < 300 s)")
    print("  time split of the training loop:")
    for name, seconds in [*split.items(), ("other (bar, progress report, loop)", other)]:
        print(f"    {name:<36s} {seconds:8.1f} s  {100 * seconds / run_s:5.1f} %")
    ppo_mb, disc = counts["ppo_minibatches"], counts["disc_steps"]
    print(
        f"  PPO: {ppo_mb} minibatch steps (all seeds), "
        f"{1000 * phase_sums['ppo'] / max(ppo_mb, 1):.1f} ms each "
        f"(~{frames / max(ppo_mb / 9, 1):.0f} frames per minibatch)"
    )
    print(f"  discriminator: {disc} steps, {1000 * phase_sums['discriminator'] / max(disc, 1):.1f} ms each")
    algo = loop.algorithm
    swaps = sum(len(slot.pool.swap_episodes(g)) for slot in algo.slots for g in algo.groups)
    print(
        f"  judge + pool: {swaps} pool swaps, each followed by {cfg.algo.bc_on_swap_steps} BC steps: "
        f"{counts['bc_steps']} BC steps in all"
    )
    n_ckpt = batches // cfg.checkpoint_every + (batches % cfg.checkpoint_every > 0)
    print(f"  checkpoints: {n_ckpt} x {1000 * checkpoint_only / max(n_ckpt, 1):.0f} ms")
    written = counts["mlflow_metrics"]
    print(
        f"  MLflow: {written} metric values written ({written / n_seeds:.0f} a seed), "
        f"{1000 * totals['mlflow_metrics'] / max(written, 1):.3f} ms each"
    )
    print(f"  peak RSS: {peak_mb:.0f} MB")
    if profiler:
        out = io.StringIO()
        pstats.Stats(profiler, stream=out).sort_stats("cumulative").print_stats(profile)
        print("\n".join(line for line in out.getvalue().splitlines() if line.strip())[:20000])
    return {
        "seeds": n_seeds,
        "wall_s": run_s + setup_s,
        "episodes": eps,
        "loop_s": run_s,
        "phases": dict(phase_sums),
        "frames_per_minibatch": frames / max(ppo_mb / 9, 1),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=1000, help="episodes to train (default 1000)")
    parser.add_argument(
        "--profile",
        type=int,
        default=0,
        metavar="N",
        help="also cProfile the loop and print its N most expensive calls (cumulative)",
    )
    parser.add_argument(
        "--seeds",
        default="1,10",
        help="seed-batch sizes to time one after the other in this process (default 1,10): each trains "
        "seeds 0..S-1 for --episodes episodes each",
    )
    parser.add_argument(
        "--paths",
        default="exact",
        help="seed_batch_exact paths to time for each batch size, in this order (default exact; e.g. "
        "exact,fast,exact,fast alternates them in one process: the shared machine's load drifts)",
    )
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides, e.g. torch_threads=1")
    args = parser.parse_args(argv)
    paths = args.paths.split(",")
    if any(p not in ("exact", "fast") for p in paths):
        raise SystemExit(f"--paths: each must be exact or fast, got {args.paths!r}")
    figures = []
    for n in (int(x) for x in args.seeds.split(",")):
        seeds = f"seeds=[{','.join(str(k) for k in range(n))}]"
        for path in paths:
            exact = f"seed_batch_exact={str(path == 'exact').lower()}"
            figures.append(run(args.episodes, [*args.overrides, seeds, exact], args.profile) | {"path": path})
            print()
    base = figures[0]
    print(f"Seed batching, {args.episodes} episodes per seed, torch_threads as configured (conf/train.yaml):")
    for f in figures:
        print(
            f"  {f['seeds']:>3d} seed(s), {f['path']:>5s}: {f['wall_s']:7.1f} s wall "
            f"({f['wall_s'] / base['wall_s']:.2f}x the first run), "
            f"{f['wall_s'] / f['seeds']:.1f} s per seed, loop {f['loop_s']:.1f} s"
        )


if __name__ == "__main__":
    sys.path.insert(0, str(REPO))
    main()
