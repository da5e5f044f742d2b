"""How cheap a batch of exact seeds can get: the floor set by the kernels each seed runs for itself.

    python benchmarks/seed_floor.py                       # S = 10 against 1, the main job's config
    python benchmarks/seed_floor.py --seeds 5 --repeats 5
    python benchmarks/seed_floor.py --loop 1000            # also the whole loop's floor (~14 min)

With ``seed_batch_exact`` (the default) seed k of a batch is its solo run bit for bit because it runs its
own matrix products (one ``addmm`` per layer on its own rows, their backward ``mm``) and ``tanh``: kernels
whose rounding depends on the operands' shapes and layout (:mod:`magaisil.seeding`). S seeds therefore cost
at least S times those kernels, however little else a step costs. This script collects one batch of the main
job (``make train``'s config, 1 torch thread) as one seed and as S seeds, then times a PPO update (9 epochs
of about one episode per minibatch) and a discriminator update (3 steps per episode) on it, and measures the
time of those per-seed kernels with ``torch.profiler``. The floor of an S-seed update is the solo update's
wall time minus its kernels plus the S seeds' kernels: what the batch would cost if every per-seed
overhead (dispatch, autograd nodes, copies, Python) were gone and only the solo run's remained.

``--loop N`` also trains N episodes at 1 and at S seeds (``train_speed.run``) and prints the loop's floor:
its measured S-seed time with the PPO and discriminator phases at their floors, every other phase as it
was measured. It measures, it never asserts; the load average is printed because other processes skew it.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from pathlib import Path

from train_speed import MAKE_TRAIN, main_job

REPO = Path(__file__).resolve().parents[1]
# The kernels a seed runs on its own operands in the exact path (forward, backward, the penalty's second).
PER_SEED_KERNELS = ("aten::mm", "aten::addmm", "aten::tanh", "aten::tanh_backward")
ONE_THREAD = "torch_threads=1"  # make train's config (train_speed's MAKE_TRAIN) on one torch thread


@contextlib.contextmanager
def quiet_stderr():
    """The profiler's native start/stop lines (written to fd 2 by kineto, past Python's sys.stderr) muted."""
    saved = os.dup(2)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def build(n_seeds: int, cfg, minibatch: float | None):
    """The job of ``cfg`` (seeds 0..S-1), one collected and relabelled batch of it, and each seed's episodes'
    worth of it: ``minibatch`` frames an episode, else the loop's own (the demonstrations')."""
    from magaisil.rundir import seed_configs
    from magaisil.training.build import build_job

    job = build_job(seed_configs(cfg))
    batch = next(iter(job.collector))
    job.collector.shutdown()
    job.algorithm.relabel(batch)
    frames = batch.numel() // n_seeds
    worth = [frames / minibatch if minibatch else run.episodes_worth(frames) for run in job.runs]
    return job, batch, worth


def measure(
    n_seeds: int, repeats: int, overrides: list[str], minibatch: float | None
) -> dict[str, dict[str, float]]:
    """Per update kind: its mean wall time and the per-seed kernels' self CPU time, in seconds."""
    import torch
    from torch.profiler import ProfilerActivity, profile

    seeds = ",".join(str(k) for k in range(n_seeds))
    with main_job([ONE_THREAD, f"seeds=[{seeds}]", *overrides]) as cfg:
        job, batch, worth = build(n_seeds, cfg, minibatch)
        print(f"  {n_seeds} seed(s): {batch.numel() // n_seeds / worth[0]:.0f} frames a PPO minibatch")
        algo = job.algorithm
        updates = {
            "PPO": lambda: algo.update_policy(batch.clone(), worth),
            "discriminator": lambda: algo.update_reward_model(batch.clone(), worth),
        }
        out: dict[str, dict[str, float]] = {}
        with torch.random.fork_rng(devices=[]):
            for name, update in updates.items():
                update()  # warm-up: allocator, first-call dispatch
                t = time.perf_counter()
                for _ in range(repeats):
                    update()
                wall = (time.perf_counter() - t) / repeats
                with quiet_stderr(), profile(activities=[ProfilerActivity.CPU]) as prof:
                    update()
                kernels = sum(e.self_cpu_time_total for e in prof.key_averages() if e.key in PER_SEED_KERNELS)
                out[name] = {"wall": wall, "kernels": kernels / 1e6}
        for run in job.runs:
            run.tracker.end("KILLED")  # a measurement, not a run
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=10, help="the batch size S to compare with one seed")
    parser.add_argument("--repeats", type=int, default=3, help="timed updates of each kind (default 3)")
    parser.add_argument(
        "--loop",
        type=int,
        default=0,
        metavar="N",
        help="first train N episodes at 1 and S seeds; the updates then use that loop's minibatch size",
    )
    parser.add_argument(
        "--minibatch",
        type=float,
        default=None,
        help="frames a PPO minibatch (an episode's worth); default: the loop's at its start (--loop's mean)",
    )
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides")
    args = parser.parse_args(argv)
    if args.seeds < 2:
        raise SystemExit(f"--seeds: a batch of at least 2 seeds, got {args.seeds}")
    s, loops = args.seeds, train_loops(args.loop, args.seeds, args.overrides) if args.loop else None
    minibatch = loops[1]["frames_per_minibatch"] if loops else args.minibatch
    load = os.getloadavg()[0]
    solo = measure(1, args.repeats, args.overrides, minibatch)
    batch = measure(s, args.repeats, args.overrides, minibatch)
    job = " ".join([*MAKE_TRAIN, ONE_THREAD])
    print(f"Exact seed batch, {job}: one collected batch, {args.repeats} timed updates each")
    after = os.getloadavg()[0]
    print(f"  load average (1 min) before/after: {load:.2f} / {after:.2f} on {os.cpu_count()} CPUs")
    head = f"{'1 seed':>8s} {'kernels':>8s} {f'{s} seeds':>9s} {'kernels':>8s} {'floor':>8s}"
    print(f"  {'update':<14s} {head}")
    floors: dict[str, float] = {}
    for name in solo:
        one, many = solo[name], batch[name]
        floor = one["wall"] - one["kernels"] + many["kernels"]
        floors[name] = floor / one["wall"]
        print(
            f"  {name:<14s} {1000 * one['wall']:6.0f}ms {1000 * one['kernels']:6.0f}ms "
            f"{1000 * many['wall']:7.0f}ms {1000 * many['kernels']:6.0f}ms {1000 * floor:6.0f}ms   "
            f"measured {many['wall'] / one['wall']:.2f}x one seed, floor {floor / one['wall']:.2f}x"
        )
    if loops:
        loop_floor(args.loop, s, floors, *loops)


def train_loops(episodes: int, s: int, overrides: list[str]) -> tuple[dict, dict]:
    """``train_speed.run`` at 1 and at S seeds: the loops' times, phases and minibatch sizes."""
    from train_speed import run

    seeds = f"seeds=[{','.join(str(k) for k in range(s))}]"
    one = run(episodes, [*overrides, ONE_THREAD, "seeds=[0]"], 0)
    many = run(episodes, [*overrides, ONE_THREAD, seeds], 0)
    return one, many


def loop_floor(episodes: int, s: int, floors: dict[str, float], one: dict, many: dict) -> None:
    """The S-seed loop with its PPO and discriminator phases at their floors, the other phases as measured."""
    at_floor = many["loop_s"]
    for name, phase in (("PPO", "ppo"), ("discriminator", "discriminator")):
        at_floor -= many["phases"][phase] - floors[name] * one["phases"][phase]
    print(
        f"\nLoop, {episodes} episodes: 1 seed {one['loop_s']:.1f} s, {s} seeds {many['loop_s']:.1f} s "
        f"({many['loop_s'] / one['loop_s']:.2f}x); with PPO and the discriminator at their floors "
        f"{at_floor:.1f} s ({at_floor / one['loop_s']:.2f}x one seed)"
    )


if __name__ == "__main__":
    sys.path.insert(0, str(REPO))
    main()
