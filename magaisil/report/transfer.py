"""The sim-to-sim transfer table: every trained policy of a sweep tested greedily on both models.

``python -m magaisil.report.transfer outputs/sweeps/transfer [more sweep dirs] --out docs/results/transfer``
finds each finished job (``.hydra/config.yaml`` beside a ``checkpoint.pt``), runs its final policy greedily
on Tasks I-III under the Nomoto and the manoeuvring model (the training run's env config otherwise), and
writes ``report.md``: per training row (algorithm, demonstrations, the model trained on, whose demonstrations)
x test model x task, the success rate and the evaluation returns (rliable's IQM with its stratified-bootstrap
95 % interval; the mean with the report's mean interval, Student-t by default), the termination reasons and
the change from the model trained on to the other; ``success.png``; and ``trajectories_<task>.png``, one
policy's episode under both models.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from omegaconf import OmegaConf
from tqdm import tqdm

from magaisil.cli import quiet_libraries
from magaisil.data.episode import Episode
from magaisil.envs.dynamics import DYNAMICS
from magaisil.envs.geometry import load_task
from magaisil.evaluate import evaluate_checkpoint
from magaisil.plotting import plot_trajectories, save_figure
from magaisil.report.jobs import jobs_from_dir
from magaisil.report.labels import TASKS
from magaisil.report.robust import Estimate, interval_name, iqm_and_mean, mean_difference
from magaisil.rundir import OutputExistsError, refuse_existing_output
from magaisil.training.checkpoint import CHECKPOINT_NAME

MODELS = tuple(sorted(DYNAMICS, key=lambda m: m != "nomoto"))  # nomoto first


@dataclass(frozen=True)
class Row:
    """A training configuration: the table's row, over seeds."""

    algo: str
    demos: str
    trained_on: str
    demos_of: str

    @property
    def label(self) -> str:
        return f"{self.algo.upper()} {self.demos}, trained on {self.trained_on} (demos of {self.demos_of})"


@dataclass
class Job:
    row: Row
    seed: int
    run_dir: Path
    env: dict


@dataclass
class Cell:
    """Per (row, test model, task): one entry per seed."""

    success: list[float] = field(default_factory=list)
    returns: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    ends: Counter = field(default_factory=Counter)


def find_jobs(sweep_dirs: Sequence[Path]) -> list[Job]:
    """Every finished seed of the sweeps: a seed batch's job (``seeds=[...]``) is one Hydra job whose seeds
    each have a run dir (:func:`magaisil.report.jobs.jobs_from_dir`); a seed with no checkpoint is left out.
    """
    jobs = []
    for sweep in sweep_dirs:
        for config in sorted(Path(sweep).rglob(".hydra/config.yaml")):
            cfg = OmegaConf.load(config)
            model = cfg.env.dynamics.model
            demos_of = OmegaConf.select(cfg, "demos.dynamics") or model
            row = Row(cfg.algo.name, cfg.demos.name, model, demos_of)
            env = OmegaConf.to_container(cfg.env, resolve=True)
            for seed_job in jobs_from_dir(config.parent.parent):
                if (seed_job.run_dir / CHECKPOINT_NAME).exists():
                    jobs.append(Job(row, int(seed_job.seed), seed_job.run_dir, env))
    return jobs


def test_policy(job: Job, model: str, task: str, episodes: int) -> list[Episode]:
    env = {**job.env, "dynamics": {**job.env["dynamics"], "model": model}}
    return evaluate_checkpoint(job.run_dir, load_task(task), episodes=episodes, env_overrides=env)


def evaluate(jobs: Sequence[Job], episodes: int, tasks: Sequence[str]) -> dict[tuple[Row, str, str], Cell]:
    cells: dict[tuple[Row, str, str], Cell] = defaultdict(Cell)
    for job in tqdm(jobs, desc="greedy tests", unit="seed"):
        for model in MODELS:
            for task in tasks:
                eps = test_policy(job, model, task, episodes)
                cell = cells[(job.row, model, task)]
                cell.success.append(float(np.mean([e.success for e in eps])))
                for agent in eps[0].agents:
                    cell.returns[agent].append(float(np.mean([e.agents[agent].eval_return for e in eps])))
                cell.ends.update(e.end_reason for e in eps)
    return cells


def _ordered(cells: dict[tuple[Row, str, str], Cell]) -> list[tuple[tuple[Row, str, str], Cell]]:
    return sorted(cells.items(), key=lambda kv: (kv[0][0].label, MODELS.index(kv[0][1]), kv[0][2]))


def markdown(cells: dict[tuple[Row, str, str], Cell], jobs: Sequence[Job], figures: Sequence[Path]) -> str:
    seeds = defaultdict(set)
    for job in jobs:
        seeds[job.row].add(job.seed)
    lines = [
        "# Sim-to-sim transfer: Nomoto and REMUS 100 manoeuvring dynamics",
        "",
        "Each final policy tested greedily on both vehicle models (the training env otherwise). Per seed, "
        "the success rate and the mean evaluation return over its test episodes; over seeds, the mean "
        f"success with its 95 % {interval_name()} interval and the interquartile mean (IQM) of the returns "
        "with its 95 % stratified-bootstrap interval (rliable, Agarwal et al. 2021); 'all ok': seeds that "
        "succeed in every test episode; ends: "
        "termination reasons over all test episodes.",
        "",
        "| Row | seeds | tested on | task | success | all ok | leader return (IQM) | follower return (IQM) "
        "| ends |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for (row, model, task), cell in _ordered(cells):
        ends = ", ".join(f"{k} {v}" for k, v in cell.ends.most_common())
        success = iqm_and_mean(cell.success, bounds=(0.0, 1.0))[1]
        leader = iqm_and_mean(cell.returns.get("leader_0", []))[0]
        follower = iqm_and_mean(cell.returns.get("follower_0", []))[0]
        lines.append(
            f"| {row.label} | {len(seeds[row])} | {model} | {task} | {_percent(success)} | "
            f"{sum(x == 1.0 for x in cell.success)}/{len(cell.success)} | {leader.text()} | "
            f"{follower.text()} | {ends} |"
        )
    lines += [
        "",
        "## The cost of the other model",
        "",
        "Per training row and task: the policy tested on the model it was not trained on, minus tested on "
        f"its own (mean over seeds, 95 % {interval_name()} interval; an interval below 0 is a loss).",
        "",
        "| Row | task | success: other - own | leader return: other - own | follower return: other - own |",
        "|---|---|---|---|---|",
    ]
    for (row, model, task), own in _ordered(cells):
        if model != row.trained_on:
            continue
        other = cells.get((row, next(m for m in MODELS if m != model), task))
        if other is None:
            continue
        diffs = [mean_difference(other.success, own.success, 1.0, bounds=(-1.0, 1.0))]
        diffs += [mean_difference(other.returns[a], own.returns[a]) for a in ("leader_0", "follower_0")]
        lines.append(
            f"| {row.label} | {task} | {_percent(diffs[0], signed=True)} | {diffs[1].text()} | "
            f"{diffs[2].text()} |"
        )
    lines += ["", *(f"![{f.stem}]({f.name})" for f in figures), ""]
    return "\n".join(lines)


def _percent(e: Estimate, signed: bool = False) -> str:
    sign = "+" if signed else ""
    return f"{100 * e.point:{sign}.0f} % [{100 * e.low:{sign}.0f}, {100 * e.high:{sign}.0f}]"


def success_figure(cells: dict[tuple[Row, str, str], Cell], out: Path, tasks: Sequence[str]) -> Path:
    """Per task, the success of each training row on each test model: bars at the mean over seeds with
    their bootstrap interval, one dot per seed."""
    rows = sorted({row for row, _, _ in cells}, key=lambda r: r.label)
    fig = Figure(figsize=(4.0 + 2.2 * len(rows), 3.2 * len(tasks)), layout="constrained")
    width = 0.8 / len(MODELS)
    for i, task in enumerate(tasks):
        ax = fig.add_subplot(len(tasks), 1, i + 1)
        for j, model in enumerate(MODELS):
            xs = np.arange(len(rows)) + (j - (len(MODELS) - 1) / 2) * width
            for x, row in zip(xs, rows):
                cell = cells.get((row, model, task))
                if cell is None:
                    continue
                e = iqm_and_mean(cell.success, bounds=(0.0, 1.0))[1]
                ax.bar(x, e.point, width, color=f"C{j}", alpha=0.6, label=model if x == xs[0] else None)
                ax.errorbar(x, e.point, [[e.point - e.low], [e.high - e.point]], color="k", capsize=3)
                ax.plot(np.full(len(cell.success), x), cell.success, "k.", alpha=0.5)
        ax.set_xticks(np.arange(len(rows)), [r.label.replace(", ", "\n") for r in rows], fontsize=7)
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel(f"{task}: success")
        ax.legend(title="tested on", fontsize=7)
    return save_figure(fig, out / "success.png")


def trajectory_figures(jobs: Sequence[Job], out: Path, tasks: Sequence[str]) -> list[Path]:
    """The first MAGAISIL job trained on the default model (else the first job), under both models."""
    if not jobs:
        return []
    chosen = next((j for j in jobs if j.row.algo == "magaisil" and j.row.trained_on == MODELS[0]), jobs[0])
    paths = []
    for task in tasks:
        runs = {f"tested on {m}": test_policy(chosen, m, task, 1)[0] for m in MODELS}
        title = f"{task}: {chosen.row.label}, seed {chosen.seed}"
        paths.append(
            save_figure(
                plot_trajectories(load_task(task), runs, title=title), out / f"trajectories_{task}.png"
            )
        )
    return paths


def report(
    sweep_dirs: Sequence[Path],
    out: Path,
    *,
    episodes: int = 3,
    tasks: Sequence[str] = TASKS,
    overwrite: bool = False,
) -> Path:
    path = out / "report.md"
    refuse_existing_output(path, "--out", overwrite)
    jobs = find_jobs(sweep_dirs)
    if not jobs:
        raise FileNotFoundError(
            f"{', '.join(map(str, sweep_dirs))}: no finished job (a checkpoint beside .hydra/)"
        )
    cells = evaluate(jobs, episodes, tasks)
    out.mkdir(parents=True, exist_ok=True)
    figures = [success_figure(cells, out, tasks), *trajectory_figures(jobs, out, tasks)]
    path.write_text(markdown(cells, jobs, figures))
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="magaisil.report.transfer", description=__doc__.splitlines()[0])
    parser.add_argument("sweep_dirs", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, default=Path("outputs/reports/transfer"))
    parser.add_argument("--episodes", type=int, default=3, help="greedy test episodes per cell and seed")
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument("--overwrite", action="store_true", help="replace a report already in --out")
    args = parser.parse_args(argv)
    quiet_libraries()
    try:
        path = report(
            args.sweep_dirs, args.out, episodes=args.episodes, tasks=args.tasks, overwrite=args.overwrite
        )
    except (FileNotFoundError, OutputExistsError) as err:
        print(f"magaisil.report.transfer: error: {err}", file=sys.stderr)
        return 2
    print(f"transfer report: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
