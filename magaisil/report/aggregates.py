"""The report's robust-aggregate section (rliable, Agarwal et al. 2021): per row the IQM and mean of the
final returns with stratified-bootstrap intervals, the probability of improvement of every comparison the
paper and the ablations make, and their figures (per-seed points, IQM learning curves with bootstrap bands).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from magaisil.envs.core import group_of
from magaisil.plotting import moving_average, save_figure
from magaisil.plotting.common import PALETTE, REFERENCE_COLOR, cycle, new_figure
from magaisil.report.contributions import CONTRIBUTIONS
from magaisil.report.labels import GROUPS, SIL, SIL_OPT, SIL_SUB, TASK_LABELS, curve_figures, title
from magaisil.report.robust import REPS, Estimate, interval_name, iqm_curve, probability_of_improvement
from magaisil.report.rows import WINDOW, Row, by_label, stack_curves
from magaisil.report.runs import Run
from magaisil.report.verdicts import MIN_SEEDS, interval

# (what is compared, row a, row b): P(a seed of a beats a seed of b).
COMPARISONS = (
    ("MAGAISIL-sub vs MAGAIL-sub (the pool)", SIL, SIL_SUB),
    ("MAGAISIL-sub vs MAGAIL-opt", SIL, SIL_OPT),
    *((name, a, b) for name, a, b in CONTRIBUTIONS if (a, b) != (SIL, SIL_SUB)),
)
MEASURES = (("greedy", "returns"), ("training", "final"))


def _task1(rows: Sequence[Row]) -> dict[str, Row]:
    return {r.label: r for r in rows if r.task == "task1" and r.seeds > 0}


def improvements(rows: Sequence[Row]) -> list[tuple[str, str, str, Estimate]]:
    """(comparison, agent, measure, P(improvement)) for every comparison whose rows are present."""
    t = _task1(rows)
    out = []
    for name, a, b in COMPARISONS:
        if a not in t or b not in t:
            continue
        for agent in t[a].returns:
            for what, attr in MEASURES:
                mine, ref = getattr(t[a], attr), getattr(t[b], attr)
                if agent in mine and agent in ref:
                    p = probability_of_improvement(mine[agent].values, ref[agent].values)
                    out.append((name, agent, what, p))
    return out


def section(rows: Sequence[Row], figures: Sequence[Path], out: Path) -> list[str]:
    """The markdown of the robust aggregates."""
    t = _task1(rows)
    if not t:
        return []
    agents = list(next(iter(t.values())).returns)
    head = ["Row", "Seeds"] + [
        f"{a} {what} {stat}" for a in agents for what, _ in MEASURES for stat in ("IQM", "mean")
    ]
    lines = [
        "## Robust aggregates (rliable)",
        "",
        "Task I, per row: the interquartile mean (IQM) and the mean over seeds of each seed's greedy test "
        "return and of its training return (last 50 episodes): the IQM with its 95 % stratified-bootstrap "
        f"interval ({REPS} resamples of the seeds; Agarwal et al. 2021, `rliable`), the mean with its 95 % "
        f"{interval_name()} interval.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for label, row in t.items():
        cells = [title(label), str(row.seeds)]
        for a in agents:
            for _, attr in MEASURES:
                s = getattr(row, attr).get(a)
                cells += (
                    ["n/a", "n/a"]
                    if s is None
                    else [s.iqm.text() if s.n >= MIN_SEEDS else interval(s), interval(s)]
                )
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "Probability of improvement P(a seed of the first row scores more than a seed of the second; ties "
        "half), with its 95 % stratified-bootstrap interval: above 0.5 with the whole interval means the "
        "first row is better.",
        "",
        "| Comparison | Agent | Measure | P(improvement) |",
        "|---|---|---|---|",
    ]
    lines += [f"| {name} | {agent} | {what} | {p.text(2)} |" for name, agent, what, p in improvements(rows)]
    lines += ["", *[f"![{p.name}]({p.relative_to(out).as_posix()})" for p in figures]]
    return lines


def write_figures(runs: Sequence[Run], rows: Sequence[Row], levels: Mapping, out: Path) -> list[Path]:
    """Per-seed points with IQM intervals, the probability-of-improvement chart, IQM learning curves."""
    t = _task1(rows)
    if not t:
        return []
    paths = [_points(t, levels, out)]
    found = improvements(rows)
    if found:
        paths.append(_improvements(found, out))
    paths += _iqm_curves(runs, levels, out)
    return paths


def _points(t: Mapping[str, Row], levels: Mapping, out: Path) -> Path:
    agents = list(next(iter(t.values())).returns)
    fig = new_figure((4.5 * len(agents) * 2, 0.45 * len(t) + 1.8))
    axes = fig.subplots(1, 2 * len(agents), sharey=True, squeeze=False)[0]
    labels = list(t)
    rng = np.random.default_rng(0)
    for i, (agent, (what, attr)) in enumerate((a, m) for a in agents for m in MEASURES):
        ax = axes[i]
        for y, label in enumerate(labels):
            s = getattr(t[label], attr).get(agent)
            if s is None:
                continue
            jitter = y + rng.uniform(-0.15, 0.15, len(s.values))
            ax.scatter(s.values, jitter, s=12, color="0.35", alpha=0.7, zorder=3, gid=f"seeds:{label}")
            ax.errorbar(
                s.iqm.point,
                y,
                xerr=[[s.iqm.point - s.iqm.low], [s.iqm.high - s.iqm.point]],
                fmt="D",
                color=PALETTE[0],
                ms=6,
                capsize=3,
                zorder=4,
            )
        for d, style in (("suboptimal", "--"), ("optimal", ":")):
            ax.axvline(levels[d][group_of(agent)], color=REFERENCE_COLOR, ls=style, lw=1.1)
        ax.set_title(f"{agent}, {what} return", fontsize=9)
        ax.grid(alpha=0.3, axis="x")
    axes[0].set_yticks(range(len(labels)), [title(k) for k in labels], fontsize=8)
    fig.suptitle("Task I final returns: each seed (grey), IQM with 95 % bootstrap CI (blue); demo levels red")
    return save_figure(fig, out / "robust_final_returns.png")


def _improvements(found: Sequence[tuple[str, str, str, Estimate]], out: Path) -> Path:
    fig = new_figure((9.0, 0.32 * len(found) + 1.5))
    ax = fig.add_subplot()
    for y, (*_, p) in enumerate(found):
        ax.errorbar(
            p.point, y, xerr=[[p.point - p.low], [p.high - p.point]], fmt="o", color=PALETTE[0], capsize=3
        )
    ax.axvline(0.5, color=REFERENCE_COLOR, lw=1.0, ls="--")
    ax.set_yticks(range(len(found)), [f"{n} - {a} {w}" for n, a, w, _ in found], fontsize=7)
    ax.set_xlim(0, 1)
    ax.set_xlabel("P(improvement), 95 % stratified-bootstrap CI")
    ax.invert_yaxis()
    ax.grid(alpha=0.3, axis="x")
    return save_figure(fig, out / "robust_probability_of_improvement.png")


def _iqm_curves(runs: Sequence[Run], levels: Mapping, out: Path) -> list[Path]:
    groups = by_label(runs)
    if not groups:
        return []
    agents = next(iter(groups.values()))[0].agents
    paths = []
    for figure, labels in curve_figures(groups).items():
        for g in GROUPS:
            agent = next(a for a in agents if group_of(a) == g)
            fig = new_figure((8.0, 4.8))
            ax = fig.add_subplot()
            for label, color in zip(labels, cycle(PALETTE, len(labels))):
                curves = moving_average(
                    stack_curves([r.curves[agent] for r in groups[label]], shortest=True), WINDOW
                )
                for seed in curves:
                    ax.plot(seed, color=color, lw=0.5, alpha=0.25)
                x, iqm, low, high = iqm_curve(curves)
                ax.fill_between(x, low, high, color=color, alpha=0.25, lw=0)
                ax.plot(x, iqm, color=color, lw=2.0, label=f"{title(label)} (n={curves.shape[0]})")
            for d, style in (("suboptimal", "--"), ("optimal", ":")):
                ax.axhline(levels[d][g], color=REFERENCE_COLOR, ls=style, lw=1.1, label=f"{d} demos")
            ax.set_xlabel("training episode")
            ax.set_ylabel("cumulative evaluation reward")
            ax.set_title(f"IQM learning curve: {g} ({agent}), {TASK_LABELS['task1']}, {figure}", fontsize=10)
            ax.grid(alpha=0.3)
            ax.legend(
                fontsize=7,
                title=f"IQM over seeds, 95 % bootstrap band, {WINDOW}-ep. average",
                title_fontsize=7,
            )
            paths.append(save_figure(fig, out / f"robust_iqm_curve_{figure}_{g}.png"))
    return paths
