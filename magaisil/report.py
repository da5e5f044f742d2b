"""The paper's results from a finished sweep: ``python -m magaisil.report outputs/sweeps/paper``.

The sweep directory says which jobs there should be (Hydra's ``multirun.yaml`` and each job's ``.hydra/``);
everything measured is read back from MLflow, the record every job writes, so the report shows what was
logged and a job whose run is missing or did not finish is listed as missing instead of quietly shrinking a
mean. Each final policy (the run's ``checkpoint/`` artifact) is then evaluated greedily on Tasks I-III, the
paper's transfer test. Output, under ``outputs/reports/<sweep name>/``: learning curves, the trajectory and
time-series figures of MAGAISIL-suboptimal against MAGAIL-optimal per task, and ``report.md`` with the
table, a verdict per claim of the paper, the missing runs and the machine.
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
import os
import platform
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mlflow.tracking import MlflowClient
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from magaisil.data.demos import DemoStore, demo_paths
from magaisil.data.episode import Episode
from magaisil.envs.core import END_REASONS
from magaisil.plotting import mean_confidence_interval, plot_learning_curves, save_figure
from magaisil.plotting import moving_average as _moving_average
from magaisil.training.checkpoint import CHECKPOINT_NAME

TASKS = ("task1", "task2", "task3")
TASK_LABELS = {"task1": "Task I", "task2": "Task II", "task3": "Task III"}
DEMOS = ("optimal", "suboptimal")
GROUPS = ("leader", "follower")
# Table and figure order: the paper's three first, then the baselines.
ORDER = (
    "magaisil-suboptimal",
    "magail-suboptimal",
    "magail-optimal",
    "gasil-suboptimal",
    "bc-suboptimal",
    "ippo-suboptimal",
)
PAPER_CURVES = ORDER[:3]
FEATURED = ("magaisil-suboptimal", "magail-optimal")  # the paper's trajectory and time-series figures
CONFIDENCE = 0.95
WINDOW = 20  # moving average of the training curves: the figures' smoothing and the "level reached" test
CLOSE = 0.05  # "close": means within 5% of the reference, or overlapping confidence intervals
FINAL_EPISODES = 50  # "final training return": mean of each seed's last 50 training episodes


# ------------------------------------------------------------------------------------------------ records


@dataclass
class Job:
    """One job of the sweep, as Hydra recorded it; ``job_dir`` is None for a job that never started."""

    overrides: tuple[str, ...]
    job_dir: Path | None = None
    algo: str | None = None
    demos: str | None = None
    seed: int | None = None
    run_dir: Path | None = None
    experiment: str | None = None
    tracking_uri: str | None = None

    @property
    def key(self) -> str:
        return f"{self.algo}-{self.demos}"

    @property
    def name(self) -> str:
        if self.algo is None:
            return " ".join(self.overrides)
        return f"{label(self.key)} seed {self.seed}"


@dataclass
class Run:
    """What a finished job logged to MLflow, plus its greedy evaluations (set by :func:`evaluate_runs`)."""

    job: Job
    run_id: str
    curves: dict[str, np.ndarray]  # agent -> training eval return per episode (NaN where a step is missing)
    success: np.ndarray
    end_reasons: np.ndarray  # index into END_REASONS per training episode
    wall_s: float
    start_ms: int
    end_ms: int | None
    checkpoint: Path | None = None
    checkpoint_source: str = "none"  # artifact | run_dir | none
    evals: dict[str, list[Episode]] = field(default_factory=dict)

    @property
    def agents(self) -> list[str]:
        return list(self.curves)


@dataclass
class Missing:
    job: Job
    reason: str


@dataclass
class Summary:
    """Mean of per-seed values with its Student-t confidence interval (zero width for one seed)."""

    mean: float
    low: float
    high: float
    n: int

    @property
    def half(self) -> float:
        return self.high - self.mean


@dataclass
class Row:
    """One line of the results table: an algorithm (with its demonstrations) on one task."""

    algo: str
    task: str
    seeds: int
    returns: dict[str, Summary]  # agent -> greedy evaluation return over seeds
    success_rate: float
    episodes: int
    end_reasons: Counter
    first_suboptimal: dict[str, int | None]  # agent -> training episodes until the level (None: never)
    first_optimal: dict[str, int | None]
    wall_s: Summary


def label(key: str) -> str:
    """``magaisil-suboptimal`` -> ``MAGAISIL-suboptimal``, as the paper names its curves."""
    algo, _, demos = key.partition("-")
    return f"{algo.upper()}-{demos}"


def group_of(agent: str) -> str:
    return "leader" if agent.startswith("leader") else "follower"


def _order(keys: Iterable[str]) -> list[str]:
    keys = set(keys)
    return [k for k in ORDER if k in keys] + sorted(keys - set(ORDER))


# ----------------------------------------------------------------------------------------- the sweep's jobs


def planned_overrides(sweep_dir: Path) -> list[tuple[str, ...]] | None:
    """Every job's overrides, expanded from ``multirun.yaml`` the way Hydra's basic sweeper did it.

    None when the sweep used another sweeper (or left no ``multirun.yaml``): then only the jobs that
    started, having a directory, are known.
    """
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    path = sweep_dir / "multirun.yaml"
    if not path.is_file():
        return None
    hydra = OmegaConf.load(path).hydra
    if not str(OmegaConf.select(hydra, "sweeper._target_", default="")).endswith("BasicSweeper"):
        return None
    params = OmegaConf.to_container(hydra.sweeper.params, resolve=True) if hydra.sweeper.params else {}
    arguments = [f"{k}={v}" for k, v in params.items()] + list(hydra.overrides.task)
    parsed = OverridesParser.create().parse_overrides(arguments)
    return [tuple(job) for job in BasicSweeper.split_arguments(parsed, None)[0]]


def sqlite_absolute(uri: str, cwd: Path) -> str:
    """A relative sqlite URI as the job saw it: relative to the job's working directory (as the Tracker)."""
    if uri.startswith("sqlite:///") and not uri.startswith("sqlite:////"):
        return f"sqlite:///{(cwd / uri.removeprefix('sqlite:///')).resolve()}"
    return uri


def job_from_dir(job_dir: Path) -> Job:
    """A started job from its ``.hydra/`` files: its choices, the run_dir its MLflow run is tagged with."""
    hydra_dir = job_dir / ".hydra"
    cfg = OmegaConf.load(hydra_dir / "config.yaml")
    hydra_cfg = OmegaConf.load(hydra_dir / "hydra.yaml")
    overrides = OmegaConf.load(hydra_dir / "overrides.yaml")
    cwd = Path(OmegaConf.select(hydra_cfg, "hydra.runtime.cwd", default=str(job_dir)))
    output_dir = Path(OmegaConf.select(hydra_cfg, "hydra.runtime.output_dir", default=str(job_dir)))
    # ${hydra:...} is a resolver only a running Hydra app has; with the job's hydra.yaml merged in, the same
    # value is an ordinary interpolation (e.g. conf/experiment/paper.yaml's run_dir, the job directory).
    merged = OmegaConf.merge(cfg, hydra_cfg)
    raw = str(OmegaConf.to_container(cfg, resolve=False)["run_dir"])
    merged.run_dir = raw.replace("${hydra:", "${hydra.")
    try:
        run_dir = Path(str(merged.run_dir))
    except OmegaConfBaseException:  # an interpolation these files cannot resolve: the job directory it is
        run_dir = output_dir
    run_dir = (run_dir if run_dir.is_absolute() else cwd / run_dir).resolve()
    return Job(
        overrides=tuple(overrides),
        job_dir=job_dir,
        algo=str(cfg.algo.name),
        demos=str(cfg.demos.name),
        seed=int(cfg.seed),
        run_dir=run_dir,
        experiment=str(OmegaConf.select(merged, "mlflow.experiment") or merged.task.name),
        tracking_uri=sqlite_absolute(str(merged.mlflow.tracking_uri), cwd),
    )


def find_jobs(sweep_dir: Path) -> list[Job]:
    """The started jobs (a ``.hydra/config.yaml`` below the sweep dir) and planned ones that never started."""
    jobs = [job_from_dir(p.parent.parent) for p in sorted(sweep_dir.rglob(".hydra/config.yaml"))]
    planned = planned_overrides(sweep_dir)
    started = {frozenset(j.overrides) for j in jobs}
    jobs += [Job(overrides=o) for o in planned or [] if frozenset(o) not in started]
    return jobs


# -------------------------------------------------------------------------------------------- from MLflow


def metric_series(client: MlflowClient, run_id: str, key: str) -> np.ndarray:
    """A metric's history as an array indexed by step; the last value logged wins, NaN where none was."""
    values: dict[int, float] = {}
    for m in sorted(client.get_metric_history(run_id, key), key=lambda m: (m.step, m.timestamp)):
        values[m.step] = m.value
    out = np.full(max(values, default=-1) + 1, np.nan)
    for step, value in values.items():
        out[step] = value
    return out


def fetch_checkpoint(
    client: MlflowClient, run_id: str, run_dir: Path | None, dst: Path
) -> tuple[Path | None, str]:
    """The final checkpoint from the run's artifact; the run_dir copy only when the artifact is missing."""
    try:
        dst.mkdir(parents=True, exist_ok=True)
        path = Path(client.download_artifacts(run_id, f"checkpoint/{CHECKPOINT_NAME}", str(dst)))
        if path.is_file():
            return path, "artifact"
    except Exception:  # MLflow raises several types for an absent artifact
        pass
    if run_dir is not None and (run_dir / CHECKPOINT_NAME).is_file():
        return run_dir / CHECKPOINT_NAME, "run_dir"
    return None, "none"


def load_runs(
    jobs: Sequence[Job],
    checkpoint_dir: Path,
    *,
    tracking_uri: str | None = None,
    experiment: str | None = None,
) -> tuple[list[Run], list[Missing]]:
    """Each job's newest MLflow run (by its ``run_dir`` tag); a job without a FINISHED one is missing."""
    clients: dict[str, MlflowClient] = {}
    runs: list[Run] = []
    missing: list[Missing] = []
    for job in jobs:
        if job.job_dir is None:
            missing.append(Missing(job, "never started: no job directory in the sweep"))
            continue
        uri = tracking_uri or job.tracking_uri
        name = experiment or job.experiment
        client = clients.setdefault(uri, MlflowClient(tracking_uri=uri))
        exp = client.get_experiment_by_name(name)
        found = (
            []
            if exp is None
            else client.search_runs(
                [exp.experiment_id],
                filter_string=f"tags.run_dir = '{job.run_dir}'",
                order_by=["attributes.start_time DESC"],
                max_results=1,
            )
        )
        if not found:
            missing.append(
                Missing(job, f"no MLflow run tagged run_dir={job.run_dir} in experiment {name!r} of {uri}")
            )
            continue
        r = found[0]
        if r.info.status != "FINISHED":
            missing.append(Missing(job, f"MLflow run {r.info.run_id} is {r.info.status}, not FINISHED"))
            continue
        agents = sorted(
            (k.removeprefix("eval_return.") for k in r.data.metrics if k.startswith("eval_return.")),
            key=lambda a: (group_of(a) != "leader", a),
        )
        rid = r.info.run_id
        # The job's wall time so far, logged once per batch: its largest value is the last one (batches that
        # finish no episode share a step, so "last by step" would be ambiguous).
        wall = [m.value for m in client.get_metric_history(rid, "time.wall_s")]
        ckpt, source = fetch_checkpoint(client, rid, job.run_dir, checkpoint_dir / rid)
        runs.append(
            Run(
                job=job,
                run_id=rid,
                curves={a: metric_series(client, rid, f"eval_return.{a}") for a in agents},
                success=metric_series(client, rid, "episode.success"),
                end_reasons=metric_series(client, rid, "episode.end_reason"),
                wall_s=max(wall, default=math.nan),
                start_ms=r.info.start_time,
                end_ms=r.info.end_time,
                checkpoint=ckpt,
                checkpoint_source=source,
            )
        )
    return runs, missing


def demo_levels(task: str = "task1") -> dict[str, dict[str, float]]:
    """Mean evaluation return per agent group of the shipped optimal and sub-optimal demonstrations."""
    levels = {}
    for demos in DEMOS:
        store = DemoStore.load(demo_paths(task, demos)[0])
        levels[demos] = {g: store.mean_episode_return(g) for g in GROUPS}
    return levels


def evaluate_runs(runs: Sequence[Run], episodes: int, tasks: Sequence[str] = TASKS) -> None:
    """Greedy episodes of each final policy on each task (the paper's test of the final policies)."""
    from magaisil.envs.geometry import load_task
    from magaisil.evaluate import evaluate_checkpoint

    loaded = {t: load_task(t) for t in tasks}
    for run in runs:
        if run.checkpoint is None:
            continue
        for t, task in loaded.items():
            run.evals[t] = evaluate_checkpoint(run.checkpoint, task, episodes=episodes, greedy=True)


# -------------------------------------------------------------------------------------------- aggregation


def summarize(values: Sequence[float], confidence: float = CONFIDENCE) -> Summary:
    """Mean and Student-t interval of per-seed values (plotting's statistics, so table and bands agree)."""
    arr = np.asarray(values, dtype=np.float64)
    mean, low, high = mean_confidence_interval(arr, confidence)
    return Summary(float(mean), float(low), float(high), int(np.sum(~np.isnan(arr))))


def stack_curves(curves: Sequence[np.ndarray], *, shortest: bool = False) -> np.ndarray:
    """Seeds' curves of unequal length as one (n_seeds, n_episodes) array, NaN-padded; with ``shortest``
    cut at the shortest curve instead, so that every column is a mean over all seeds (the figures)."""
    length = min(len(c) for c in curves) if shortest else max(len(c) for c in curves)
    out = np.full((len(curves), length), np.nan)
    for i, c in enumerate(curves):
        out[i, : min(len(c), length)] = c[:length]
    return out


def first_reached(curves: np.ndarray, level: float, window: int = WINDOW) -> int | None:
    """Training episodes until the seed-mean of the ``window``-episode moving average first reaches ``level``.

    The same moving average and mean as the learning-curve figure, so the number can be read off it.
    """
    mean = mean_confidence_interval(_moving_average(np.atleast_2d(curves), window), CONFIDENCE, axis=0)[0]
    hits = np.flatnonzero(np.asarray(mean) >= level)
    return int(hits[0]) + 1 if hits.size else None


def by_algorithm(runs: Iterable[Run]) -> dict[str, list[Run]]:
    groups: dict[str, list[Run]] = {}
    for run in sorted(runs, key=lambda r: r.job.seed or 0):
        groups.setdefault(run.job.key, []).append(run)
    return {k: groups[k] for k in _order(groups)}


def aggregate(
    runs: Sequence[Run], levels: Mapping[str, Mapping[str, float]], tasks: Sequence[str] = TASKS
) -> list[Row]:
    """The results table: per algorithm and task, greedy returns over seeds and the training-curve facts."""
    rows = []
    for key, group in by_algorithm(runs).items():
        agents = group[0].agents
        curves = {a: stack_curves([r.curves[a] for r in group], shortest=True) for a in agents}
        first = {d: {a: first_reached(curves[a], levels[d][group_of(a)]) for a in agents} for d in DEMOS}
        wall = summarize([r.wall_s for r in group])
        for task in tasks:
            evaluated = [r for r in group if task in r.evals]
            episodes = [ep for r in evaluated for ep in r.evals[task]]
            returns = {
                a: summarize([np.mean([ep.agents[a].eval_return for ep in r.evals[task]]) for r in evaluated])
                for a in agents
            }
            success = float(np.mean([ep.success for ep in episodes])) if episodes else math.nan
            rows.append(
                Row(
                    algo=key,
                    task=task,
                    seeds=len(evaluated),
                    returns=returns,
                    success_rate=success,
                    episodes=len(episodes),
                    end_reasons=Counter(ep.end_reason for ep in episodes),
                    first_suboptimal=first["suboptimal"],
                    first_optimal=first["optimal"],
                    wall_s=wall,
                )
            )
    return rows


def training_summary(runs: Sequence[Run]) -> dict[str, dict[str, object]]:
    """Per algorithm: episodes trained, final training return per agent (last 50 episodes), success, ends."""
    out: dict[str, dict[str, object]] = {}
    for key, group in by_algorithm(runs).items():
        ends = Counter(END_REASONS[int(i)] for r in group for i in r.end_reasons[~np.isnan(r.end_reasons)])
        out[key] = {
            "episodes": [int(np.sum(~np.isnan(r.curves[r.agents[0]]))) for r in group],
            "final": {
                a: summarize([np.nanmean(r.curves[a][-FINAL_EPISODES:]) for r in group])
                for a in group[0].agents
            },
            "success": float(np.nanmean(np.concatenate([r.success for r in group]))),
            "ends": ends,
        }
    return out


# ------------------------------------------------------------------------------------------------ verdicts


def fmt(s: Summary) -> str:
    return "n/a" if s.n == 0 or math.isnan(s.mean) else f"{s.mean:.1f} ± {s.half:.1f}"


def surpasses(s: Summary, level: float) -> str:
    """yes: the whole CI lies above the level; inconclusive: only the mean does; no otherwise."""
    if s.low > level:
        return "yes"
    return "inconclusive" if s.mean > level else "no"


def close_or_better(a: Summary, b: Summary) -> str:
    """yes when ``a``'s mean is at least ``b``'s, or within CLOSE of it, or their CIs overlap; the reason is
    named, since overlapping CIs of few seeds only say the two cannot be told apart."""
    if a.mean >= b.mean:
        return "yes (better)"
    if abs(a.mean - b.mean) <= CLOSE * abs(b.mean):
        return f"yes (within {CLOSE:.0%})"
    return "yes (CIs overlap)" if a.high >= b.low and b.high >= a.low else "no"


def combine(outcomes: Iterable[str]) -> str:
    outcomes = list(outcomes)
    if outcomes and all(o.startswith("yes") for o in outcomes):
        return "yes"
    return "no" if "no" in outcomes else "inconclusive"


def _when(n: int | None) -> str:
    return "never" if n is None else f"after {n} episodes"


def verdicts(rows: Sequence[Row], levels: Mapping[str, Mapping[str, float]]) -> list[str]:
    """One line per claim of the paper, judged from the table's numbers with the thresholds of the page."""
    table = {(r.algo, r.task): r for r in rows}
    sil, opt, sub = "magaisil-suboptimal", "magail-optimal", "magail-suboptimal"

    def row(algo: str, task: str) -> Row | None:
        r = table.get((algo, task))
        return r if r is not None and r.seeds > 0 else None

    def line(title: str, parts: list[str], outcomes: list[str]) -> str:
        return f"- **{title}** {'; '.join(parts)}. Verdict: **{combine(outcomes)}**."

    def not_judged(title: str, *needed: str) -> str:
        return f"- **{title}** Not judged: no evaluated run of {' / '.join(label(n) for n in needed)}."

    out = []
    title = "Claim 1: MAGAISIL surpasses the sub-optimal demonstrations (Task I)."
    s = row(sil, "task1")
    if s is None:
        out.append(not_judged(title, sil))
    else:
        parts, outcomes = [], []
        for a, v in s.returns.items():
            level = levels["suboptimal"][group_of(a)]
            outcomes.append(surpasses(v, level))
            parts.append(
                f"{a}: MAGAISIL-suboptimal {fmt(v)} vs the sub-optimal demos' {level:.1f} -> {outcomes[-1]}"
            )
        out.append(line(title, parts, outcomes))

    title = "Claim 2: MAGAISIL (sub-optimal demos) is close to or better than MAGAIL-optimal (Task I)."
    s, o = row(sil, "task1"), row(opt, "task1")
    if s is None or o is None:
        out.append(not_judged(title, sil, opt))
    else:
        outcomes = [close_or_better(s.returns[a], o.returns[a]) for a in s.returns]
        parts = [
            f"{a}: MAGAISIL-suboptimal {fmt(s.returns[a])} vs MAGAIL-optimal {fmt(o.returns[a])} -> {v}"
            for a, v in zip(s.returns, outcomes)
        ]
        out.append(line(title, parts, outcomes))

    title = "Claim 3: MAGAIL from sub-optimal demos stays at (or below) their level."
    m = row(sub, "task1")
    if m is None:
        out.append(not_judged(title, sub))
    else:
        parts, outcomes = [], []
        for a, v in m.returns.items():
            level, top = levels["suboptimal"][group_of(a)], levels["optimal"][group_of(a)]
            above = surpasses(v, level)
            outcomes.append("yes" if above != "yes" and m.first_optimal[a] is None else "no")
            parts.append(
                f"{a}: greedy {fmt(v)} vs the sub-optimal demos' {level:.1f} (surpasses: {above}), "
                f"training curve reaches the optimal demos' {top:.1f} {_when(m.first_optimal[a])} "
                f"-> {outcomes[-1]}"
            )
        out.append(line(title, parts, outcomes))

    title = "Claim 4: MAGAISIL's Task I policy transfers to Tasks II and III as well as MAGAIL-optimal's."
    pairs = [(row(sil, t), row(opt, t)) for t in ("task2", "task3")]
    if any(s is None or o is None for s, o in pairs):
        out.append(not_judged(title, sil, opt))
    else:
        parts, outcomes = [], []
        for s, o in pairs:
            for a in s.returns:
                outcomes.append(close_or_better(s.returns[a], o.returns[a]))
                parts.append(
                    f"{TASK_LABELS[s.task]} {a}: {fmt(s.returns[a])} vs {fmt(o.returns[a])} -> {outcomes[-1]}"
                )
            parts.append(f"{TASK_LABELS[s.task]} success {s.success_rate:.0%} vs {o.success_rate:.0%}")
        out.append(line(title, parts, outcomes))
    return out


# ------------------------------------------------------------------------------------------------- figures


def write_learning_curves(
    runs: Sequence[Run], levels: Mapping[str, Mapping[str, float]], out: Path
) -> list[Path]:
    """Per agent group: the paper's three algorithms, and every algorithm of the sweep."""
    groups = by_algorithm(runs)
    if not groups:
        return []
    agents = next(iter(groups.values()))[0].agents
    lines = {"optimal demos": levels["optimal"], "sub-optimal demos": levels["suboptimal"]}
    paths = []
    for g in GROUPS:
        agent = next(a for a in agents if group_of(a) == g)
        curves = {
            label(k): stack_curves([r.curves[agent] for r in rs], shortest=True) for k, rs in groups.items()
        }
        paper = {label(k): curves[label(k)] for k in PAPER_CURVES if k in groups} or curves
        for name, subset in ((f"learning_curve_{g}.png", paper), (f"learning_curve_all_{g}.png", curves)):
            fig = plot_learning_curves(
                subset,
                agent_label=f"{g} ({agent}), Task I",
                confidence=CONFIDENCE,
                levels={k: v[g] for k, v in lines.items()},
                smooth=WINDOW,
            )
            paths.append(save_figure(fig, out / name))
    return paths


def representative(runs: Sequence[Run], task: str) -> Run | None:
    """The seed with the median total greedy return on ``task``: typical, not the best one picked."""
    scored = sorted(
        (
            sum(np.mean([ep.agents[a].eval_return for ep in r.evals[task]]) for a in r.agents),
            r.job.seed or 0,
            i,
        )
        for i, r in enumerate(runs)
        if task in r.evals
    )
    return runs[scored[(len(scored) - 1) // 2][2]] if scored else None


def write_task_figures(runs: Sequence[Run], out: Path, tasks: Sequence[str] = TASKS) -> dict[str, list[Path]]:
    """The paper's trajectory, wall-distance, leader-distance and heading figures per task."""
    from magaisil.envs.geometry import load_task
    from magaisil.evaluate import reference_episode, write_plots

    groups = by_algorithm(runs)
    shown = [k for k in FEATURED if k in groups] or list(groups)
    figures = {}
    for task in tasks:
        episodes = {}
        for key in shown:
            r = representative(groups[key], task)
            if r is not None:
                episodes[f"{label(key)} (seed {r.job.seed})"] = r.evals[task][0]
        if episodes:
            reference = reference_episode(task, "suboptimal") if task == "task1" else None
            figures[task] = write_plots(load_task(task), episodes, out / task, reference)
    return figures


# ------------------------------------------------------------------------------------------------ markdown


def _ends(counter: Counter) -> str:
    return ", ".join(f"{r} {counter[r]}" for r in END_REASONS if counter[r]) or "-"


def _firsts(firsts: Mapping[str, int | None]) -> str:
    return " / ".join("never" if n is None else str(n) for n in firsts.values())


def _duration(s: Summary) -> str:
    if s.mean < 120:
        return f"{s.mean:.0f} ± {s.half:.0f} s"
    return f"{s.mean / 60:.1f} ± {s.half / 60:.1f} min"


def results_table(rows: Sequence[Row]) -> list[str]:
    if not rows:
        return ["No finished runs."]
    agents = list(rows[0].returns)
    names = " / ".join(agents)
    head = (
        ["Algorithm", "Task", "Seeds"]
        + [f"{a} return" for a in agents]
        + [
            "Success",
            "Termination reasons",
            f"Episodes to sub-optimal level ({names})",
            f"Episodes to optimal level ({names})",
            "Training wall time per seed",
        ]
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        success = "n/a" if math.isnan(r.success_rate) else f"{r.success_rate:.0%} of {r.episodes}"
        cells = (
            [label(r.algo), TASK_LABELS.get(r.task, r.task), str(r.seeds)]
            + [fmt(r.returns[a]) for a in agents]
            + [
                success,
                _ends(r.end_reasons),
                _firsts(r.first_suboptimal),
                _firsts(r.first_optimal),
                _duration(r.wall_s),
            ]
        )
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def machine_lines(runs: Sequence[Run], sweep_dir: Path, report_s: float) -> list[str]:
    import torch

    multirun = sweep_dir / "multirun.yaml"
    launcher, threads = "unknown", "unknown"
    if multirun.is_file():
        cfg = OmegaConf.load(multirun)
        target = str(OmegaConf.select(cfg, "hydra.launcher._target_", default="unknown"))
        n_jobs = OmegaConf.select(cfg, "hydra.launcher.n_jobs", default=None)
        launcher = target.rsplit(".", 1)[-1] + (f", n_jobs {n_jobs}" if n_jobs is not None else "")
        threads = str(OmegaConf.select(cfg, "torch_threads", default="unknown"))
    starts = [r.start_ms for r in runs]
    ends = [r.end_ms for r in runs if r.end_ms]
    elapsed = (max(ends) - min(starts)) / 60000 if starts and ends else math.nan
    total = sum(r.wall_s for r in runs if not math.isnan(r.wall_s)) / 60
    return [
        f"- Report machine: {platform.platform()}, {platform.machine()}, {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}, torch {torch.__version__}",
        f"- Sweep launcher: {launcher}; torch_threads per job: {threads}",
        f"- Sweep elapsed (first run start to last run end, from MLflow): {elapsed:.1f} min; "
        f"training wall time summed over runs: {total:.1f} min",
        f"- This report (checkpoint download, greedy evaluations, figures): {report_s / 60:.1f} min",
    ]


def write_markdown(
    path: Path,
    *,
    sweep_dir: Path,
    runs: Sequence[Run],
    missing: Sequence[Missing],
    rows: Sequence[Row],
    levels: Mapping[str, Mapping[str, float]],
    eval_episodes: int,
    curves: Sequence[Path],
    task_figures: Mapping[str, Sequence[Path]],
    report_s: float,
) -> Path:
    out = path.parent
    rel = [p.relative_to(out).as_posix() for p in curves]
    train = training_summary(runs)
    agents = runs[0].agents if runs else []
    lines = [
        f"# Results of sweep `{sweep_dir.name}`",
        "",
        f"Sweep `{sweep_dir}`, {len(runs)} finished runs, {len(missing)} missing; generated "
        f"{dt.datetime.now().isoformat(timespec='seconds')}. Metrics, checkpoints and wall times are "
        "read from MLflow.",
        "",
        "## Demonstration levels (Task I)",
        "",
        "| Demonstrations | " + " | ".join(GROUPS) + " |",
        "|---|" + "---|" * len(GROUPS),
    ]
    lines += [f"| {d} | " + " | ".join(f"{levels[d][g]:.1f}" for g in GROUPS) + " |" for d in DEMOS]
    lines += [
        "",
        "## Results",
        "",
        f"Returns: mean greedy evaluation return over seeds ± the half-width of its {CONFIDENCE:.0%} "
        f"Student-t interval, each seed's final policy run {eval_episodes} greedy episode(s) per task "
        "(identical ones without env disturbances, so the interval is the spread over seeds). "
        "Success and termination reasons count those episodes. Episodes to a level: training episodes "
        f"on Task I until the seed-mean of the {WINDOW}-episode moving average of the training curve "
        "first reaches the demonstrations' level (the curve of the learning-curve figures), or never.",
        "",
        *results_table(rows),
        "",
        "## Verdicts",
        "",
        f"Thresholds: *surpasses* = the whole {CONFIDENCE:.0%} CI lies above the level (only the mean: "
        f"inconclusive); *close to or better* = mean at least the reference's, or within {CLOSE:.0%} "
        "of it, or overlapping CIs. A claim holds (yes) when it holds for every agent.",
        "",
        *verdicts(rows, levels),
        "",
        "## Training (Task I)",
        "",
        "| Algorithm | Episodes per seed | "
        + "".join(f"Final {a} return (last {FINAL_EPISODES}) | " for a in agents)
        + "Success | Termination reasons |",
        "|---|---|" + "---|" * (len(agents) + 2),
    ]
    for key, t in train.items():
        finals = " | ".join(fmt(s) for s in t["final"].values())
        episodes = ", ".join(map(str, t["episodes"]))
        lines.append(f"| {label(key)} | {episodes} | {finals} | {t['success']:.0%} | {_ends(t['ends'])} |")
    lines += ["", "## Missing runs", ""]
    lines += [f"- {m.job.name} ({m.job.job_dir or 'no job directory'}): {m.reason}" for m in missing] or [
        "None."
    ]
    fallback = [r for r in runs if r.checkpoint_source != "artifact"]
    if fallback:
        lines += ["", "Checkpoints not taken from the MLflow artifact `checkpoint/checkpoint.pt`:", ""]
        lines += [
            f"- {r.job.name}: "
            + (
                "read from its run_dir, the artifact is missing"
                if r.checkpoint_source == "run_dir"
                else "none found, not evaluated"
            )
            for r in fallback
        ]
    lines += [
        "",
        "## Machine and time",
        "",
        *machine_lines(runs, sweep_dir, report_s),
        "",
        "## Figures",
        "",
        f"Learning curves (Task I, mean over seeds, {CONFIDENCE:.0%} band, {WINDOW}-episode moving "
        "average, up to the shortest seed's episode count; red: the demonstrations' levels). "
        "`learning_curve_all_*` adds the baselines.",
        "",
    ]
    lines += [f"![{p}]({p})" for p in rel]
    shown = [k for k in FEATURED if any(r.job.key == k for r in runs)]
    compared = " and ".join(label(k) for k in shown) or "every algorithm"
    lines += [
        "",
        f"Greedy test of the final policies of {compared} (per algorithm the seed with the median "
        "total return), Task I with the sub-optimal demonstration in red:",
        "",
    ]
    for task, paths in task_figures.items():
        links = ", ".join(f"[{p.stem}]({p.relative_to(out).as_posix()})" for p in paths)
        lines.append(f"- {TASK_LABELS.get(task, task)}: {links}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# ------------------------------------------------------------------------------------------------ the app


def report(
    sweep_dir: Path,
    out: Path,
    *,
    eval_episodes: int = 5,
    tracking_uri: str | None = None,
    experiment: str | None = None,
    tasks: Sequence[str] = TASKS,
) -> Path:
    """Load, evaluate, aggregate, draw and write; returns the path of ``report.md``."""
    t0 = time.perf_counter()
    jobs = find_jobs(sweep_dir)
    if not jobs:
        raise FileNotFoundError(f"{sweep_dir}: no Hydra jobs (.hydra/config.yaml) and no multirun.yaml")
    levels = demo_levels("task1")
    with tempfile.TemporaryDirectory(prefix="magaisil-report-") as tmp:
        runs, missing = load_runs(jobs, Path(tmp), tracking_uri=tracking_uri, experiment=experiment)
        evaluate_runs(runs, eval_episodes, tasks)
    rows = aggregate(runs, levels, tasks)
    out.mkdir(parents=True, exist_ok=True)
    curves = write_learning_curves(runs, levels, out)
    task_figures = write_task_figures(runs, out, tasks)
    return write_markdown(
        out / "report.md",
        sweep_dir=sweep_dir,
        runs=runs,
        missing=missing,
        rows=rows,
        levels=levels,
        eval_episodes=eval_episodes,
        curves=curves,
        task_figures=task_figures,
        report_s=time.perf_counter() - t0,
    )


def main(argv: Sequence[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(prog="python -m magaisil.report", description=__doc__.split("\n")[0])
    parser.add_argument("sweep_dir", type=Path, help="the Hydra sweep directory (hydra.sweep.dir)")
    parser.add_argument(
        "--experiment", help="MLflow experiment (default: each job's mlflow.experiment, else its task name)"
    )
    parser.add_argument("--tracking-uri", help="MLflow tracking URI (default: the jobs' mlflow.tracking_uri)")
    parser.add_argument("--eval-episodes", type=int, default=5, help="greedy episodes per policy and task")
    parser.add_argument("--out", type=Path, help="output folder (default: outputs/reports/<sweep name>)")
    args = parser.parse_args(argv)
    sweep_dir = args.sweep_dir.resolve()
    if not sweep_dir.is_dir():
        parser.error(f"{sweep_dir} is not a directory")
    if args.eval_episodes < 1:
        parser.error("--eval-episodes must be >= 1")
    out = args.out or Path("outputs") / "reports" / sweep_dir.name
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")  # one bar per checkpoint is noise
    path = report(
        sweep_dir,
        out,
        eval_episodes=args.eval_episodes,
        tracking_uri=args.tracking_uri,
        experiment=args.experiment,
    )
    print(f"report: {path}", file=sys.stderr)
    return path


if __name__ == "__main__":
    main()
