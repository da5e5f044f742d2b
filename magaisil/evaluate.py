"""Evaluate a trained policy: ``python -m magaisil.evaluate checkpoint=<run dir> task=task2``.

Two tests of the policy on any task. The paper's test: ``episodes`` runs (greedy by default) from the task's
single fixed start, whose numbers are the top-level fields of ``metrics.json`` and which the paper's plots
(trajectories, distance to the wall per AUV, leader-follower distance, follower heading deviation) show,
against a demonstration when one is given. Beside it, ``perturbed``: ``perturbed.starts`` seeded starts
within the range the experts handle (conf/evaluate.yaml), run greedy and sampled from the same starts, each
with a success rate and mean returns, the starts recorded (``metrics.json``'s ``perturbed``): a greedy
policy's result from one start is one trajectory, 0 or 1, and cannot tell a robust policy from a lucky
one. :func:`evaluate_checkpoint` is what reports reuse. An existing
evaluation in ``out_dir`` is only replaced with ``overwrite=true``; one that is current (``metrics.json``
records the checkpoint's digest and the settings, :func:`evaluation_key`; ``make train`` writes them) is
printed, not run again. A task file of your own: ``--config-dir DIR task=NAME`` for ``DIR/task/NAME.yaml``.
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING, Any

import hydra
import numpy as np
from omegaconf import DictConfig, OmegaConf

from magaisil.cli import job, quiet_libraries, run_app
from magaisil.config import register_configs
from magaisil.envs.geometry import CONF_DIR
from magaisil.rundir import OutputExistsError
from magaisil.training.checkpoint import CHECKPOINT_NAME, load_checkpoint

if TYPE_CHECKING:  # torch, torchrl and the world load when a job runs: a config error prints at once
    import torch
    from torch import nn

    from magaisil.data.episode import Episode
    from magaisil.envs.geometry import Task
    from magaisil.envs.torchrl_env import FormationEnv

register_configs()


def load_policy(state: dict[str, Any], env: FormationEnv, device: torch.device | str = "cpu") -> nn.Module:
    """The actors of a checkpoint, rebuilt for ``env`` (which may be another task or follower count)."""
    from torch import nn

    from magaisil.models import ActorCriticFactory, ObservationNormalizer, make_policy

    factory = ActorCriticFactory.from_config(state["config"]["model"], device)
    actors = {
        g: factory.actor(env, g, ObservationNormalizer(env.observation_spec[g, "observation"].shape[-1]))
        for g in env.group_map
    }
    module = nn.ModuleDict(actors)
    module.load_state_dict(state["algorithm"]["actors"])
    return make_policy(actors)


def run_policy(
    policy: nn.Module, env: FormationEnv, episodes: int, greedy: bool = True, seed: int = 0
) -> list[Episode]:
    """The first episode of each of the env's first ``episodes`` environments, in environment order (so the
    i-th episode is the i-th start, and a quick failure's second episode never stands in for a long
    episode); sampled actions from a stream seeded by ``seed``."""
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from magaisil.data.rollout import EpisodeTracker
    from magaisil.seeding import derived_seed

    td = env.reset()
    kind = ExplorationType.DETERMINISTIC if greedy else ExplorationType.RANDOM
    steps = []
    ended = torch.zeros(env.batch_size[0], dtype=torch.bool, device=env.device)
    # fork_rng: a sampled evaluation draws its actions from its own seeded stream, repeatable, and leaves
    # the caller's global generator as it was
    with torch.no_grad(), set_exploration_type(kind), torch.random.fork_rng(devices=[]):
        torch.manual_seed(derived_seed(seed, "evaluate/actions"))
        for _ in range(env.cfg.max_steps):
            step, td = env.step_and_maybe_reset(policy(td))
            steps.append(step)
            ended |= step.get(("next", "done")).reshape(-1)
            if ended.all():
                break
    batch = torch.stack(steps, dim=1)
    first_end = batch.get(("next", "done")).reshape(env.batch_size[0], -1).int().argmax(-1).tolist()
    out = []
    for b in range(min(episodes, env.batch_size[0])):
        tracker = EpisodeTracker(env.task.name, env.group_map, 1, env.cfg.sonar.sectors)
        (episode,) = tracker.process(batch[b : b + 1, : first_end[b] + 1])
        episode.episode = b
        out.append(episode)
    return out


def evaluate_checkpoint(
    checkpoint: str | Path,
    task: Task,
    *,
    episodes: int = 3,
    greedy: bool = True,
    env_overrides: dict | None = None,
    device: str = "cpu",
    seed: int = 0,
    perturbed: bool = False,
    start_range: dict[str, float] | None = None,
) -> list[Episode]:
    """``episodes`` episodes of the checkpoint's policy on ``task``, in the training run's world unless
    ``env_overrides`` gives another. From the paper's fixed start, or with ``perturbed`` each from its own
    start drawn (seeded by ``seed``) within ``start_range`` (``{"lateral": m, "heading_deg": deg}``; None:
    conf/evaluate.yaml's ``perturbed`` range); an episode's start is its trajectories' first pose."""
    env, policy = env_and_policy(
        checkpoint,
        task,
        num_envs=episodes,
        env_overrides=env_overrides,
        device=device,
        seed=seed,
        perturbed=perturbed,
        start_range=start_range,
    )
    return run_policy(policy, env, episodes, greedy, seed)


def env_and_policy(
    checkpoint: str | Path,
    task: Task,
    *,
    num_envs: int,
    env_overrides: dict | None = None,
    device: str = "cpu",
    seed: int = 0,
    perturbed: bool = False,
    start_range: dict[str, float] | None = None,
) -> tuple[FormationEnv, nn.Module]:
    """The checkpoint's actors on ``num_envs`` copies of ``task`` in the training run's world (or
    ``env_overrides``'), from the fixed start or (``perturbed``) from seeded starts within ``start_range``
    (None: conf/evaluate.yaml's): what every test of a checkpoint runs on."""
    from magaisil.envs.config import env_config
    from magaisil.envs.torchrl_env import FormationEnv

    state = load_checkpoint(Path(checkpoint), map_location=device)
    world = env_overrides if env_overrides is not None else state["config"]["env"]
    if perturbed:
        world = {**world, "start": start_range if start_range is not None else default_start_range()}
    env = FormationEnv(task, env_config(world), num_envs=num_envs, device=device, seed=seed)
    return env, load_policy(state, env, device)


def saved_defaults() -> DictConfig:
    """conf/evaluate.yaml as committed: the perturbed-start test's count, range and seed, which the report
    and the greedy analysis run with too."""
    return OmegaConf.load(CONF_DIR / "evaluate.yaml")


def start_range_of(perturbed: Any) -> dict[str, float]:
    """A ``perturbed`` config node's range of starts, as the env's ``start`` takes it."""
    return {"lateral": float(perturbed.lateral), "heading_deg": float(perturbed.heading_deg)}


def default_start_range() -> dict[str, float]:
    """The perturbed starts' range of conf/evaluate.yaml (measured by benchmarks/start_range.py)."""
    return start_range_of(saved_defaults().perturbed)


def start_poses(episodes: list[Episode]) -> list[dict[str, list[float]]]:
    """Each episode's start, ``{agent: [x m, y m, heading deg]}``: what ``metrics.json`` records."""
    return [
        {
            name: [float(t.positions[0, 0]), float(t.positions[0, 1]), float(np.degrees(t.headings[0]))]
            for name, t in ep.agents.items()
        }
        for ep in episodes
    ]


def episode_metrics(episodes: list[Episode]) -> dict[str, Any]:
    agents = list(episodes[0].agents)
    per = [
        {
            "episode": i,
            "end_reason": ep.end_reason,
            "success": ep.success,
            "length": ep.length,
            "eval_return": ep.eval_returns(),
        }
        for i, ep in enumerate(episodes)
    ]
    return {
        "episodes": per,
        "mean_eval_return": {
            a: float(np.mean([ep.agents[a].eval_return for ep in episodes])) for a in agents
        },
        "success_rate": float(np.mean([ep.success for ep in episodes])),
        "mean_length": float(np.mean([ep.length for ep in episodes])),
    }


def reference_episode(task_name: str, reference: str | None, dynamics: str = "nomoto") -> Episode | None:
    """The demonstration episode drawn beside the evaluated ones: of the vehicle model evaluated on
    (``datasets/<task>_<demos>_manoeuvring_episodes.npz`` for the manoeuvring model)."""
    from magaisil.data.demos import demo_paths
    from magaisil.data.episode import load_episodes

    if reference in (None, "none"):
        return None
    if reference == "auto":
        path = demo_paths(task_name, "suboptimal", dynamics=dynamics)[1]
        return load_episodes(path)[0] if path.exists() else None
    named = demo_paths(task_name, reference, dynamics=dynamics)[1]
    path = Path(reference) if Path(reference).suffix else named
    if not path.exists():
        raise FileNotFoundError(f"reference={reference!r}: no reference episodes at {path}")
    return load_episodes(path)[0]


def write_plots(
    task: Task, episodes: dict[str, Episode], out_dir: Path, reference: Episode | None
) -> list[Path]:
    """The paper's figures for one task: trajectories and the three time series, one PNG each."""
    from magaisil.plotting import plot_episode_panel, plot_time_series, plot_trajectories, save_figure

    paths = [
        save_figure(
            plot_trajectories(task, episodes, reference=reference, title=task.name),
            out_dir / "trajectories.png",
        )
    ]
    first = next(iter(episodes.values()))
    for agent in first.agents:
        paths.append(
            save_figure(
                plot_time_series(episodes, quantity="wall_distance", agent=agent, reference=reference),
                out_dir / f"wall_distance_{agent}.png",
            )
        )
    for agent in [a for a in first.agents if a.startswith("follower")]:
        for q in ("leader_distance", "heading_deviation"):
            paths.append(
                save_figure(
                    plot_time_series(episodes, quantity=q, agent=agent, reference=reference),
                    out_dir / f"{q}_{agent}.png",
                )
            )
    paths.append(save_figure(plot_episode_panel(task, first, reference=reference), out_dir / "panel.png"))
    return paths


def log_to_run(state: dict[str, Any], task_name: str, metrics: dict[str, Any], out_dir: Path) -> str | None:
    """The evaluation into the evaluated run's MLflow record: ``eval.<task>.*`` metrics at the frames it was
    trained for (the run's one x-axis; episodes for a run logged before), and ``metrics.json`` and the
    plots as artifacts under ``eval/<task>``. A point already there (the same evaluation again,
    ``overwrite=true``) is not logged twice. Returns why nothing was logged, or None."""
    from magaisil.training.seedrun import metrics_step
    from magaisil.training.tracking import Tracker

    train_cfg, run_id = state["config"], state.get("mlflow_run_id")
    uri = train_cfg["mlflow"]["tracking_uri"]
    if run_id is None or not Tracker.store_exists(uri):
        return f"MLflow store {uri} not found from here: the evaluation is only in {out_dir}"
    experiment = train_cfg["mlflow"]["experiment"] or train_cfg["task"]["name"]
    tracker = Tracker(uri, experiment, "", run_id=run_id, reopen=False)
    step = metrics_step(state)  # the run's frames trained (its episodes for a run logged before)
    values = {"success_rate": metrics["success_rate"], "mean_length": metrics["mean_length"]}
    values |= {f"mean_eval_return/{a}": r for a, r in metrics["mean_eval_return"].items()}
    for kind, m in perturbed_results(metrics).items():  # eval/<task>/perturbed_greedy/success_rate, ...
        values |= {f"perturbed_{kind}/success_rate": m["success_rate"]}
        values |= {f"perturbed_{kind}/mean_eval_return/{a}": r for a, r in m["mean_eval_return"].items()}
    row = {
        f"eval/{task_name}/{k}": float(v)
        for k, v in values.items()
        if tracker.last_step(f"eval/{task_name}/{k}") < step
    }
    tracker.log_metrics([(step, row)] if row else [])
    for path in sorted(out_dir.iterdir()):
        if path.is_file():
            tracker.log_artifact(path, f"eval/{task_name}")
    return None


def checkpoint_file(checkpoint: str | Path) -> Path:
    """The checkpoint ``checkpoint=`` names (a run dir or the file), or why there is none: a seed batch's
    directory names the runs inside it."""
    given = Path(checkpoint)
    path = given / CHECKPOINT_NAME if given.is_dir() else given
    if path.is_file():
        return path
    runs = sorted(
        (p.parent for p in given.glob(f"seed*/{CHECKPOINT_NAME}")), key=lambda d: (len(d.name), d.name)
    )
    if runs:
        names = ", ".join(d.name for d in runs)
        raise FileNotFoundError(
            f"checkpoint={given} is a seed batch, with no checkpoint of its own: evaluate each of its runs "
            f"({names}), e.g. checkpoint={runs[0]}"
        )
    raise FileNotFoundError(
        f"checkpoint={given}: no {CHECKPOINT_NAME} there (a run dir or a checkpoint file)"
    )


def evaluation_key(ckpt: Path, cfg: DictConfig, task: dict) -> dict[str, Any]:
    """What an evaluation is of: the checkpoint file (its digest) and every setting that changes the result.
    Recorded in ``metrics.json``; an evaluation with the same key is current (greedy runs are repeatable)."""
    return {
        "checkpoint_sha256": hashlib.sha256(ckpt.read_bytes()).hexdigest(),
        "task": task,
        "env": OmegaConf.to_container(cfg.env, resolve=True) if cfg.env is not None else None,
        "episodes": int(cfg.episodes),
        "greedy": bool(cfg.greedy),
        "seed": int(cfg.seed),
        "reference": cfg.reference,
        "perturbed": OmegaConf.to_container(cfg.perturbed, resolve=True),
    }


def stale_reason(saved: dict[str, Any], key: dict[str, Any]) -> str | None:
    """None when ``saved`` (a metrics.json) is current for ``key``, else what makes it another evaluation."""
    old = saved.get("evaluated")
    if old is None:
        return "an evaluation that does not record what it was of (written before evaluations did)"
    if old.get("checkpoint_sha256") != key["checkpoint_sha256"]:
        return f"an evaluation of another checkpoint (after {saved.get('trained_episodes', '?')} episodes)"
    changed = [f"{k}: {old.get(k)} -> {v}" for k, v in key.items() if old.get(k) != v]
    return f"an evaluation with other settings ({'; '.join(changed)})" if changed else None


def perturbed_results(metrics: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """``{"greedy": ..., "sampled": ...}`` of an evaluation from perturbed starts ({} without one)."""
    saved = metrics.get("perturbed") or {}
    return {kind: saved[kind] for kind in ("greedy", "sampled") if kind in saved}


def summary(task_name: str, metrics: dict[str, Any]) -> str:
    """The first line an evaluation prints: the paper's test and, beside it, the perturbed starts."""

    def returns(m: dict[str, Any]) -> str:
        return ", ".join(f"{a} {r:.1f}" for a, r in m["mean_eval_return"].items())

    ends = Counter(e["end_reason"] for e in metrics["episodes"])
    how = "greedy" if metrics.get("evaluated", {}).get("greedy", True) else "sampled"
    line = (
        f"{task_name}: paper's test (1 start, {how}) success {metrics['success_rate']:.0%}, mean eval return "
        f"{returns(metrics)}, ends {', '.join(f'{r} x{n}' for r, n in ends.items())}"
    )
    runs = perturbed_results(metrics)
    if runs:
        k = metrics["perturbed"]["starts"]
        rates = ", ".join(f"{kind} {m['success_rate']:.0%}" for kind, m in runs.items())
        line += f"; {k} perturbed starts: {rates}, mean eval return (greedy) {returns(runs['greedy'])}"
    return line


def perturbed_metrics(cfg: DictConfig, ckpt: Path, task: Task, overrides: dict | None) -> dict[str, Any]:
    """The evaluation from ``perturbed.starts`` seeded starts, greedy and sampled from the same starts."""
    p = cfg.perturbed
    start = start_range_of(p)
    runs = {
        kind: evaluate_checkpoint(
            ckpt,
            task,
            episodes=p.starts,
            greedy=kind == "greedy",
            env_overrides=overrides,
            device=cfg.device,
            seed=cfg.seed,
            perturbed=True,
            start_range=start,
        )
        for kind in ("greedy", "sampled")
    }
    starts = start_poses(runs["greedy"])
    if start_poses(runs["sampled"]) != starts:
        raise RuntimeError("the greedy and the sampled evaluation started from different starts")
    out: dict[str, Any] = {"starts": int(p.starts), "seed": int(cfg.seed), "range": start}
    out |= {"start_poses": starts} | {kind: episode_metrics(eps) for kind, eps in runs.items()}
    return out


def evaluate(cfg: DictConfig) -> dict[str, Any]:
    from magaisil.envs.geometry import task_from_dict

    task_dict = OmegaConf.to_container(cfg.task, resolve=True)
    task = task_from_dict(task_dict, f"task {cfg.task.name}")
    ckpt = checkpoint_file(cfg.checkpoint)
    out_dir = Path(cfg.out_dir) if cfg.out_dir else ckpt.parent / "eval" / task.name
    key = evaluation_key(ckpt, cfg, task_dict)
    existing = out_dir / "metrics.json"
    if existing.exists() and not cfg.overwrite:
        saved = json.loads(existing.read_text())
        reason = stale_reason(saved, key)
        if reason is not None:
            raise OutputExistsError(
                f"{existing} already exists, {reason}: overwrite=true replaces it, or another out_dir=... "
                f"keeps it"
            )
        print(
            f"{summary(task.name, saved)}\n  current: the evaluation in {out_dir} is of this checkpoint "
            f"({saved['trained_episodes']} episodes trained) with these settings, so it is not run again "
            f"(overwrite=true runs it again)"
        )
        return saved
    return run_evaluation(cfg, task, ckpt, out_dir, key)


def run_evaluation(
    cfg: DictConfig, task: Task, ckpt: Path, out_dir: Path, key: dict[str, Any]
) -> dict[str, Any]:
    from magaisil.envs.config import env_config

    overrides = key["env"]
    episodes = evaluate_checkpoint(
        ckpt,
        task,
        episodes=cfg.episodes,
        greedy=cfg.greedy,
        env_overrides=overrides,
        device=cfg.device,
        seed=cfg.seed,
    )
    state = load_checkpoint(ckpt)
    dynamics = env_config(overrides if overrides is not None else state["config"]["env"]).dynamics.model
    reference = reference_episode(task.name, cfg.reference, dynamics)
    metrics = episode_metrics(episodes)
    if cfg.perturbed.starts > 0:
        metrics["perturbed"] = perturbed_metrics(cfg, ckpt, task, overrides)
    metrics |= {"trained_episodes": int(state["counters"]["episodes"]), "evaluated": key}
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    plots = write_plots(task, {f"episode {i}": ep for i, ep in enumerate(episodes)}, out_dir, reference)
    not_logged = log_to_run(state, task.name, metrics, out_dir)
    print(
        f"{summary(task.name, metrics)}\n  metrics and {len(plots)} plots in {out_dir}"
        + (f"; MLflow run {state['mlflow_run_id']} (eval/{task.name})" if not_logged is None else "")
        + (f"\n  {not_logged}" if not_logged else "")
    )
    return metrics


@hydra.main(
    config_path=str(Path(__file__).resolve().parents[1] / "conf"), config_name="evaluate", version_base="1.3"
)
@job
def main(cfg: DictConfig) -> None:
    quiet_libraries(libraries=("torchrl", "mlflow"))
    evaluate(cfg)


if __name__ == "__main__":
    run_app(main, "magaisil.evaluate")
