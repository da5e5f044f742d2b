"""Aggregation: per row (a label) and task, the greedy returns over seeds and the training-curve facts.

Intervals are 95 % intervals over seeds (:mod:`magaisil.report.robust`): of the mean (what the verdicts
compare with thresholds; Student's t by default, rliable's percentile bootstrap as an option) and of the
interquartile mean (IQM, robust to an outlying seed; rliable's stratified bootstrap, Agarwal et al. 2021).
:func:`difference` gives a difference of means the same way.
"""

from __future__ import annotations

import csv
import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from magaisil.data.demos import DEFAULT_DYNAMICS, DemoStore, demo_paths
from magaisil.envs.core import END_REASONS, group_of
from magaisil.plotting import mean_confidence_interval, moving_average
from magaisil.report.labels import DEMOS, GROUPS, SUBOPTIMAL_EXPERTS, TASK_LABELS, TASKS, ordered
from magaisil.report.robust import NONE, Estimate, iqm_and_mean, mean_difference
from magaisil.report.runs import STARTS, Run

CONFIDENCE = 0.95
WINDOW = 50  # the training curve: mean of the last 50 episodes; the figures' smoothing too
FINAL_EPISODES = 50  # "final training return": mean of each seed's last 50 training episodes


@dataclass(frozen=True)
class Summary:
    """Mean of per-seed values with its bootstrap confidence interval (zero width for one seed), and their
    IQM with its interval."""

    mean: float
    low: float
    high: float
    n: int
    values: tuple[float, ...] = ()
    iqm: Estimate = NONE
    seeds: tuple[int, ...] = ()  # the seed of each value (empty: seeds 0..n-1 in order, synthetic rows)

    @property
    def half(self) -> float:
        return self.high - self.mean


NO_SUMMARY = Summary(math.nan, math.nan, math.nan, 0)


@dataclass
class Row:
    """One line of the results table: a label (algorithm, demonstrations, variant) on one task."""

    label: str
    task: str
    seeds: int
    returns: dict[str, Summary]  # agent -> greedy evaluation return over seeds
    success_rate: float  # of the greedy episodes
    episodes: int = 0
    end_reasons: Counter = field(default_factory=Counter)
    final: dict[str, Summary] = field(default_factory=dict)  # agent -> training return, last 50 (Task I)
    curves: dict[str, np.ndarray] = field(default_factory=dict)  # agent -> (seeds, episodes), shortest seed
    wall_s: Summary = NO_SUMMARY
    seed_ids: tuple[int, ...] = ()  # the seed of each row of ``curves`` (empty: 0..n-1 in order)
    # seed -> (successful greedy episodes, greedy episodes): what a subset of the seeds succeeded in
    success_by_seed: dict[int, tuple[int, int]] = field(default_factory=dict)
    # kind (greedy | sampled) -> the perturbed-start test (runs.STARTS): per seed its success rate over the
    # starts ("success") and each agent's mean return, as summaries over seeds; ``starts_k``: starts per seed
    starts: dict[str, dict[str, Summary]] = field(default_factory=dict)
    starts_k: int = 0

    def first_reached(self, agent: str, level: float) -> int | None:
        curve = self.curves.get(agent)
        return None if curve is None or curve.size == 0 else first_reached(curve, level)


def summarize(
    values: Sequence[float],
    seeds: Sequence[int] | None = None,
    interval: str | None = None,
    bounds: tuple[float, float] | None = None,
) -> Summary:
    """Mean and IQM of per-seed values (NaN dropped): the mean with its ``interval`` (t or percentile;
    default ``conf/report/statistics.yaml``), the IQM with rliable's stratified-bootstrap interval;
    ``seeds`` names the seed of each value (the replication protocol splits by them); ``bounds``: the range
    of a bounded quantity (a success rate: 0, 1), to which the t interval is cut."""
    arr = np.asarray(values, dtype=np.float64)
    if seeds is not None and len(seeds) != len(arr):
        raise ValueError(f"summarize: {len(arr)} values but {len(seeds)} seeds")
    keep = ~np.isnan(arr)
    kept = tuple(float(v) for v in arr[keep])
    if not kept:
        return NO_SUMMARY
    ids = () if seeds is None else tuple(int(s) for s, k in zip(seeds, keep) if k)
    iqm, mean = iqm_and_mean(kept, interval, bounds)
    return Summary(mean.point, mean.low, mean.high, len(kept), kept, iqm, ids)


def difference(a: Summary, b: Summary, scale: float = 1.0, interval: str | None = None) -> Summary:
    """``mean(a) - scale * mean(b)`` with its interval over both rows' seeds (:func:`mean_difference`)."""
    d = mean_difference(a.values, b.values, scale, interval)
    return Summary(d.point, d.low, d.high, d.n)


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
    mean = mean_confidence_interval(moving_average(np.atleast_2d(curves), window), CONFIDENCE, axis=0)[0]
    hits = np.flatnonzero(np.asarray(mean) >= level)
    return int(hits[0]) + 1 if hits.size else None


def by_label(runs: Iterable[Run]) -> dict[str, list[Run]]:
    """Runs grouped by their row, in the experiment's order, each group by seed."""
    groups: dict[str, list[Run]] = {}
    for run in sorted(runs, key=lambda r: r.job.seed or 0):
        groups.setdefault(run.job.key, []).append(run)
    return {k: groups[k] for k in ordered(groups)}


def aggregate(runs: Sequence[Run], tasks: Sequence[str] = TASKS) -> list[Row]:
    """The results table: per label and task, greedy returns over seeds and the training-curve facts."""
    rows = []
    for key, group in by_label(runs).items():
        agents = group[0].agents
        ids = [_seed(r, i) for i, r in enumerate(group)]
        curves = {a: stack_curves([r.curves[a] for r in group], shortest=True) for a in agents}
        final = {
            a: summarize([np.nanmean(r.curves[a][-FINAL_EPISODES:]) for r in group], ids) for a in agents
        }
        wall = summarize([r.wall_s for r in group], ids)
        for task in tasks:
            evaluated = [(i, r) for i, r in zip(ids, group) if task in r.evals]
            episodes = [ep for _, r in evaluated for ep in r.evals[task]]
            returns = {
                a: summarize(
                    [np.mean([ep.agents[a].eval_return for ep in r.evals[task]]) for _, r in evaluated],
                    [i for i, _ in evaluated],
                )
                for a in agents
            }
            starts, k = _starts(evaluated, task, agents)
            rows.append(
                Row(
                    label=key,
                    task=task,
                    seeds=len(evaluated),
                    returns=returns,
                    success_rate=float(np.mean([ep.success for ep in episodes])) if episodes else math.nan,
                    episodes=len(episodes),
                    end_reasons=Counter(ep.end_reason for ep in episodes),
                    final=final,
                    curves=curves,
                    wall_s=wall,
                    seed_ids=tuple(ids),
                    success_by_seed={
                        i: (sum(bool(ep.success) for ep in r.evals[task]), len(r.evals[task]))
                        for i, r in evaluated
                    },
                    starts=starts,
                    starts_k=k,
                )
            )
    return rows


def _starts(
    evaluated: Sequence[tuple[int, Run]], task: str, agents: Sequence[str]
) -> tuple[dict[str, dict[str, Summary]], int]:
    """Per kind of the perturbed-start test: the seeds' success rates and mean returns; starts per seed."""
    out, k = {}, 0
    for kind in STARTS:
        done = [(i, r.starts[kind][task]) for i, r in evaluated if task in r.starts.get(kind, {})]
        if not done:
            continue
        ids = [i for i, _ in done]
        k = max(k, max(len(eps) for _, eps in done))
        rates = [float(np.mean([ep.success for ep in eps])) for _, eps in done]
        out[kind] = {"success": summarize(rates, ids, bounds=(0.0, 1.0))}
        for a in agents:
            out[kind][a] = summarize(
                [np.mean([ep.agents[a].eval_return for ep in eps]) for _, eps in done], ids
            )
    return out, k


def counts(rate: float, of: float) -> tuple[int, int]:
    """(successes, episodes) of a success ``rate`` over ``of`` episodes, whole numbers as they were counted;
    a rate of unknown episodes (``of`` 1) that is no whole count keeps its fraction."""
    won = rate * of
    return (round(won) if abs(won - round(won)) < 1e-6 else won), round(of)  # type: ignore[return-value]


def starts_view(row: Row) -> Row:
    """The row as the claims read it: where the report ran the perturbed-start test, its greedy returns and
    success come from it (``starts_k`` starts a seed) instead of the paper's single fixed start."""
    greedy = row.starts.get("greedy")
    if not greedy:
        return row
    success = greedy["success"]
    by_seed = {s: counts(v, row.starts_k) for s, v in zip(success.seeds, success.values)}
    return replace(
        row,
        returns={a: greedy[a] for a in row.returns if a in greedy},
        success_rate=success.mean,
        episodes=row.starts_k * success.n,
        success_by_seed=by_seed,
    )


SEED_COLUMNS = ("label", "task", "measure", "agent", "seed", "value")


def write_seed_table(rows: Sequence[Row], path: Path, runs: Sequence[Run] = ()) -> Path:
    """Every per-seed value the report aggregates, one line each (``seeds.csv``): per task the greedy
    return per agent, the greedy success rate and its episode count (``greedy_success``,
    ``greedy_episodes``); once per row (task left empty: the one it trained on) the training return per
    agent (last 50 episodes), the training wall time and, from ``runs``, each seed's training episodes and
    their success rate (the training table's). What a reader needs to recompute a table cell, an interval,
    a verdict or a coverage study (:mod:`magaisil.report.readme`,
    ``python -m magaisil.report.coverage --seeds``)."""
    trained_by: dict[tuple[str, int], Run] = {}
    for key, group in by_label(runs).items():
        trained_by |= {(key, _seed(r, i)): r for i, r in enumerate(group)}
    with path.open("w", newline="") as f:
        out = csv.writer(f)
        out.writerow(SEED_COLUMNS)
        trained: set[str] = set()
        for row in rows:
            for agent, summary in row.returns.items():
                for seed, value in zip(summary.seeds or range(summary.n), summary.values):
                    out.writerow((row.label, row.task, "greedy_return", agent, seed, repr(value)))
            for seed, (won, of) in sorted(row.success_by_seed.items()):
                out.writerow((row.label, row.task, "greedy_success", "", seed, repr(won / of)))
                out.writerow((row.label, row.task, "greedy_episodes", "", seed, repr(float(of))))
            for kind, found in row.starts.items():  # the perturbed-start test: starts_greedy_success, ...
                for name, summary in found.items():  # "success", or an agent's return
                    rate = name == "success"
                    measure, agent = f"starts_{kind}_{'success' if rate else 'return'}", "" if rate else name
                    for seed, value in zip(summary.seeds, summary.values):
                        out.writerow((row.label, row.task, measure, agent, seed, repr(value)))
                for seed in found["success"].seeds:
                    out.writerow(
                        (row.label, row.task, f"starts_{kind}_starts", "", seed, repr(float(row.starts_k)))
                    )
            if row.label in trained or not row.final:
                continue
            trained.add(row.label)
            for agent, summary in row.final.items():
                for seed, value in zip(summary.seeds or range(summary.n), summary.values):
                    out.writerow((row.label, "", "training_return", agent, seed, repr(value)))
            for seed, value in zip(row.wall_s.seeds or range(row.wall_s.n), row.wall_s.values):
                out.writerow((row.label, "", "training_wall_s", "", seed, repr(value)))
            for seed in row.seed_ids:
                run = trained_by.get((row.label, seed))
                if run is None:
                    continue
                done = ~np.isnan(run.curves[run.agents[0]])
                out.writerow((row.label, "", "training_episodes", "", seed, repr(float(done.sum()))))
                judged = {
                    "asked": run.asked
                } | run.judge  # the trainer's answers, the learned judge's columns
                for name, value in judged.items():
                    if not math.isnan(value):
                        out.writerow((row.label, "", f"judge_{name}", "", seed, repr(float(value))))
                out.writerow(
                    (row.label, "", "training_success", "", seed, repr(float(np.nanmean(run.success))))
                )
    return path


def read_seed_table(path: Path) -> dict[tuple[str, str, str, str], dict[int, float]]:
    """(label, task, measure, agent) -> seed -> value, from :func:`write_seed_table`'s file."""
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        if tuple(reader.fieldnames or ()) != SEED_COLUMNS:
            raise ValueError(
                f"{path}: not a report's seeds.csv (columns {reader.fieldnames}, want {SEED_COLUMNS})"
            )
        table: dict[tuple[str, str, str, str], dict[int, float]] = {}
        for line in reader:
            key = (line["label"], line["task"], line["measure"], line["agent"])
            table.setdefault(key, {})[int(line["seed"])] = float(line["value"])
    return table


def _seed(run: Run, index: int) -> int:
    """The run's seed; a job that recorded none counts by its place in the row."""
    return index if run.job.seed is None else int(run.job.seed)


def firsts(row: Row, levels: Mapping[str, Mapping[str, float]]) -> dict[str, dict[str, int | None]]:
    """demos -> agent -> training episodes until the demonstrations' level (None: never)."""
    return {d: {a: row.first_reached(a, levels[d][group_of(a)]) for a in row.returns} for d in DEMOS}


def training_summary(runs: Sequence[Run]) -> dict[str, dict[str, object]]:
    """Per label: episodes trained, final training return per agent (last 50 episodes), success, ends."""
    out: dict[str, dict[str, object]] = {}
    for key, group in by_label(runs).items():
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


@dataclass(frozen=True)
class Scope:
    """What a sweep's runs trained on (the task and the dynamics model): the demonstrations' levels, the
    rows the claims read and the tasks a policy transfers to are this task's."""

    task: str = "task1"
    dynamics: str = DEFAULT_DYNAMICS

    @property
    def text(self) -> str:
        model = "" if self.dynamics == DEFAULT_DYNAMICS else f", {self.dynamics} dynamics"
        return f"{TASK_LABELS.get(self.task, self.task)}{model}"


PAPER_SCOPE = Scope()


def training_scopes(runs: Iterable[Run]) -> list[Scope]:
    """The (task, dynamics) each run trained on, read from its job's ``.hydra/config.yaml``; a run without a
    job directory counts as the paper's Task I."""
    found: dict[Scope, None] = {}
    for run in runs:
        path = run.job.job_dir / ".hydra" / "config.yaml" if run.job.job_dir else None
        if path is None or not path.is_file():
            found[PAPER_SCOPE] = None
            continue
        cfg = OmegaConf.load(path)
        task = str(OmegaConf.select(cfg, "task.name", default="task1"))
        model = str(OmegaConf.select(cfg, "env.dynamics.model", default=DEFAULT_DYNAMICS))
        found[Scope(task, model)] = None
    return list(found)


def scope_levels(scope: Scope) -> dict[str, dict[str, float]]:
    """Mean evaluation return per agent group of the shipped demonstrations of the scope's task and
    dynamics: :data:`DEMOS` (required) and each further expert of :data:`SUBOPTIMAL_EXPERTS` with a file."""
    levels = {}
    for demos in dict.fromkeys((*DEMOS, *SUBOPTIMAL_EXPERTS)):
        path = demo_paths(scope.task, demos, dynamics=scope.dynamics)[0]
        if demos not in DEMOS and not path.is_file():
            continue
        store = DemoStore.load(path)
        levels[demos] = {g: store.mean_episode_return(g) for g in GROUPS}
    return levels
