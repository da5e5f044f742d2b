"""The paper's comparison with more than one sub-optimal expert.

A sweep with rows ``magaisil-<demos>`` / ``magail-<demos>`` for several sub-optimal experts
(:data:`~magaisil.report.labels.SUBOPTIMAL_EXPERTS`, e.g. ``conf/experiment/experts.yaml``) gets a section
that, per expert, sets what the expert does (its success over fresh runs, its demonstrations' returns and
reward per step) beside what each method makes of its demonstrations (greedy and training returns, reward
per step, training success and how training episodes end), judges claims 1-3 and the pool's contribution
with that expert, and shows the discriminator on demonstration pairs over training (``discriminator.png``).
The expert's success is measured here, by running it: the shipped datasets keep completed episodes only.
"""

from __future__ import annotations

import warnings
from collections import Counter
from collections.abc import Mapping, Sequence
from functools import cache
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from magaisil.envs.core import END_REASONS, group_of
from magaisil.plotting import save_figure
from magaisil.report.contributions import RULE_POI, contributions
from magaisil.report.labels import GROUPS, SIL_OPT, SUBOPTIMAL_EXPERTS, demos_title, row_label, title
from magaisil.report.replication import load_split, replicate
from magaisil.report.rows import FINAL_EPISODES, Row, by_label, summarize
from magaisil.report.runs import Run
from magaisil.report.verdicts import expert_claims

EXPERT_RUNS = 200  # fresh runs of each expert for its success rate (seed 0, its recording epsilon)
RECENT = 100  # training episodes (the last ones) for the training success and how episodes end
DISC_TAIL = 100  # episodes (the last ones) the discriminator's diagnostics are averaged over


def experts_in(labels: Sequence[str]) -> list[str]:
    """The sub-optimal experts with a MAGAISIL or MAGAIL row in the sweep, when more than one expert has."""
    found = [d for d in SUBOPTIMAL_EXPERTS if set(_rows_of(d)) & set(labels)]
    return found if len(found) > 1 else []


def _rows_of(demos: str) -> tuple[str, str]:
    """MAGAISIL's and MAGAIL's rows from ``demos``: the pair whose difference is the pool's contribution."""
    return row_label("magaisil", demos), row_label("magail", demos)


@cache
def expert_facts(demos: str, task: str = "task1", runs: int = EXPERT_RUNS) -> dict[str, float]:
    """Success rate of the scripted expert over ``runs`` fresh episodes, and its completed episodes' mean
    return and reward per step per group."""
    from magaisil.data.record import record_episodes
    from magaisil.envs.experts import load_expert_config

    episodes, rate = record_episodes(task, load_expert_config(demos), runs, num_envs=50, seed=0)
    done = [e for e in episodes if e.success]
    facts = {"success": rate}
    for g in GROUPS:
        facts[f"return_{g}"] = float(np.mean([_group_return(e, g) for e in done]))
        facts[f"per_step_{g}"] = float(np.mean([_group_return(e, g) / e.length for e in done]))
    return facts


def _group_return(ep, group: str) -> float:
    return float(np.mean([t.eval_return for a, t in ep.agents.items() if group_of(a) == group]))


def _per_step(run: Run, agent: str, task: str = "task1") -> float:
    eps = run.evals.get(task, [])
    return float(np.mean([e.agents[agent].eval_return / e.length for e in eps])) if eps else float("nan")


def _recent_ends(runs: Sequence[Run]) -> tuple[float, Counter]:
    ends: Counter = Counter()
    for r in runs:
        codes = r.end_reasons[~np.isnan(r.end_reasons)][-RECENT:].astype(int)
        ends.update(END_REASONS[c] for c in codes)
    total = sum(ends.values())
    return (ends["success"] / total if total else float("nan")), ends


def _completed(run: Run, agent: str) -> float:
    """Mean training return of the run's completed episodes among its last :data:`RECENT`: what its
    demonstrations are made of (the recorder keeps completed runs only)."""
    curve, success = run.curves[agent], run.success
    n = min(len(curve), len(success))
    keep = np.arange(n)[(success[:n] == 1.0) & ~np.isnan(curve[:n])][-RECENT:]
    return float(np.mean(curve[keep])) if keep.size else float("nan")


def _pair(values: Mapping[str, float], key: str) -> str:
    return " / ".join(f"{values[f'{key}_{g}']:.{3 if key == 'per_step' else 1}f}" for g in GROUPS)


def table(runs: Sequence[Run], rows: Sequence[Row], experts: Sequence[str]) -> list[str]:
    by = by_label(runs)
    task1 = {r.label: r for r in rows if r.task == "task1"}
    lines = [
        "| Expert | expert success | demos return L / F | demos per step L / F | row | greedy success | "
        "greedy return L / F | greedy per step L / F | training return L / F | training success | "
        "completed training episodes' return L / F | training episodes end |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for demos in experts:
        facts = expert_facts(demos)
        head = (
            f"| {demos_title(demos)} | {facts['success']:.0%} | {_pair(facts, 'return')} | "
            f"{_pair(facts, 'per_step')} |"
        )
        for label in _rows_of(demos):
            if label not in by or label not in task1:
                continue
            group, row = by[label], task1[label]
            agents = group[0].agents
            greedy = " / ".join(f"{row.returns[a].mean:.1f}" for a in agents)
            steps = " / ".join(f"{summarize([_per_step(r, a) for r in group]).mean:.3f}" for a in agents)
            final = " / ".join(f"{row.final[a].mean:.1f}" for a in agents)
            rate, ends = _recent_ends(group)
            ended = ", ".join(f"{k} {v}" for k, v in ends.most_common())
            completed = " / ".join(f"{summarize([_completed(r, a) for r in group]).mean:.1f}" for a in agents)
            lines.append(
                f"{head} {title(label)} | {row.success_rate:.0%} | {greedy} | {steps} | {final} | "
                f"{rate:.0%} | {completed} | {ended} |"
            )
            head = "| | | | |"
    return lines


def disc_table(runs: Sequence[Run], labels: Sequence[str]) -> list[str]:
    by = by_label(runs)
    lines = [
        "| row | group | D on demonstration pairs | D on the agent's pairs | accuracy on demos | "
        "accuracy on the agent's |",
        "|---|---|---|---|---|---|",
    ]
    for label in labels:
        for g in GROUPS:
            cells = []
            for name in ("d_expert", "d_agent", "accuracy_expert", "accuracy_agent"):
                values = [_tail(r.disc.get(f"{name}_{g}")) for r in by.get(label, [])]
                s = summarize(values)
                cells.append("n/a" if s.n == 0 else f"{s.mean:.2f} [{s.low:.2f}, {s.high:.2f}]")
            lines.append(f"| {title(label)} | {g} | " + " | ".join(cells) + " |")
    return lines


def _tail(series: np.ndarray | None) -> float:
    if series is None or series.size == 0:
        return float("nan")
    kept = series[~np.isnan(series)]
    return float(np.mean(kept[-DISC_TAIL:])) if kept.size else float("nan")


def disc_figure(runs: Sequence[Run], labels: Sequence[str], out: Path) -> Path | None:
    """Per group: D on demonstration pairs (solid) and on the agent's own pairs (dashed), median over seeds
    against training episodes, per row; the last column is each row's training success (moving 50)."""
    by = by_label(runs)
    present = [k for k in labels if any(r.disc for r in by.get(k, []))]
    if not present:
        return None
    fig = Figure(figsize=(15.0, 4.2), layout="constrained")
    axes = [fig.add_subplot(1, len(GROUPS) + 1, i + 1) for i in range(len(GROUPS) + 1)]
    for i, label in enumerate(present):
        color = f"C{i}"
        for ax, g in zip(axes, GROUPS):
            for name, style in (("d_expert", "-"), ("d_agent", "--")):
                curve = _median([r.disc.get(f"{name}_{g}") for r in by[label]])
                if curve is not None:
                    name_it = f"{title(label)}: {name}" if g == GROUPS[0] else None
                    ax.plot(curve, style, color=color, label=name_it)
        success = _median([_moving(r.success) for r in by[label]])
        if success is not None:
            axes[-1].plot(success, color=color, label=title(label))
    for ax, g in zip(axes, GROUPS):
        ax.set(title=f"{g}: discriminator D (1: looks like the demos)", xlabel="episode", ylim=(0, 1))
    axes[-1].set(title="training success (moving 50, median over seeds)", xlabel="episode", ylim=(0, 1))
    axes[0].legend(fontsize=6)
    axes[-1].legend(fontsize=6)
    return save_figure(fig, out / "discriminator.png")


def _moving(x: np.ndarray, window: int = 50) -> np.ndarray:
    x = np.nan_to_num(np.asarray(x, dtype=float))
    return np.convolve(x, np.ones(window) / window, mode="valid") if x.size >= window else x


def _median(series: Sequence[np.ndarray | None]) -> np.ndarray | None:
    """Median over seeds of per-episode series (carried forward over the episodes a series has no value)."""
    kept = [_ffill(s) for s in series if s is not None and np.isfinite(s).any()]
    if not kept:
        return None
    n = min(len(s) for s in kept)
    with warnings.catch_warnings():  # the episodes before a series' first value are NaN for every seed
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(np.stack([s[:n] for s in kept]), axis=0)


def _ffill(s: np.ndarray) -> np.ndarray:
    s = np.asarray(s, dtype=float).copy()
    for i in range(1, len(s)):
        if np.isnan(s[i]):
            s[i] = s[i - 1]
    return s


def section(runs: Sequence[Run], rows: Sequence[Row], levels, out: Path) -> list[str]:
    """The markdown of the expert study, empty when the sweep has one sub-optimal expert only."""
    labels = list(dict.fromkeys(r.label for r in rows))
    experts = experts_in(labels)
    if not experts:
        return []
    gail_rows = [k for k in labels if k.startswith(("magail-", "magaisil-"))]  # the rows with a discriminator
    figure = disc_figure(runs, gail_rows, out)
    lines = [
        "## Two sub-optimal experts: claims 1-3 with each (Task I)",
        "",
        f"Expert success: the scripted expert's share of {EXPERT_RUNS} fresh runs that complete (its "
        "demonstrations keep completed runs only); demos return and per step: those completed runs. Per "
        "row: greedy success and returns (the results table's), the greedy reward per step (return / "
        f"length), the training return (last {FINAL_EPISODES} episodes) and, over each seed's last {RECENT} "
        "training episodes (stochastic policy), the success rate and how they end; the completed training "
        f"episodes' return: the mean over each seed's last {RECENT} completed ones, comparable with the "
        "demonstrations, which are completed runs. Means over seeds; L / F: leader / follower.",
        "",
        *table(runs, rows, experts),
        "",
    ]
    pool, split = [], load_split()
    lines += [f"Each verdict is replicated on two halves of the seeds ({split.text}), as the claims are.", ""]
    for demos in experts:
        lines += [f"**With the {demos_title(demos)} expert's demonstrations:**", ""]
        lines += [v.line() for v in replicate(lambda r, d=demos: expert_claims(r, levels, d), rows, split)]
        lines.append("")
        pool.append((f"The pool, {demos_title(demos)} demos", *_rows_of(demos)))
    lines += [f"**The self-imitation pool with each expert** ({RULE_POI}):", ""]
    lines += [v.line() for v in replicate(lambda r: contributions(r, pool), rows, split)]
    lines += [
        "",
        "**The discriminator on demonstration pairs.** D near 1 means a pair looks like the demonstrations; "
        "the learning reward is -log(1 - D). Per seed the mean over the updates of its last "
        f"{DISC_TAIL} episodes, then the mean over seeds with its 95 % stratified-bootstrap interval:",
        "",
        *disc_table(runs, gail_rows),
        "",
    ]
    if figure is not None:
        lines += [f"![discriminator]({figure.relative_to(out).as_posix()})", ""]
    if SIL_OPT in labels:
        lines.append(f"Claim 2's reference for every expert is {title(SIL_OPT)} of this sweep.")
    return lines
