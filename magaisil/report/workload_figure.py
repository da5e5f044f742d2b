"""How the workload study's figure is drawn (:mod:`.workload` picks what goes in it): per agent, the final
training return (upper panel) and the episodes until the training curve reaches the level (lower panel)
against the answers asked per run, one series per line of rows or per single row.

The lower panels plot a point for every row that reaches the level; a row that never does is an ``x`` on the
"never" line drawn above every reached point, so a budget that never gets there is visible, not missing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from magaisil.envs.core import group_of
from magaisil.report.rows import FINAL_EPISODES

if TYPE_CHECKING:
    from magaisil.report.workload import Point

NEVER = "never"  # the gid of the lower panels' never markers ("reached": of the reached points)


@dataclass(frozen=True)
class Series:
    """Rows drawn together: a line (by answers asked) or a single marker."""

    name: str
    rows: Sequence[Point]
    marker: str = "o"
    linestyle: str = "-"


def curve_points(pts: Sequence[Point], modes: Sequence[str]) -> dict[str, list[Point]]:
    """Lines of the figure: per selector and learned-judge mode of ``modes`` ("" first: none), the rational
    simulated rows by answers asked; the unlimited row (every offer asked, no learned judge) ends every line
    without one."""
    rational = [p for p in pts if p.judge == "simulated" and not p.noise and p.learned in modes]
    unlimited = [p for p in rational if p.budget is None and not p.learned]
    lines = {}
    for mode in modes:
        rows = [p for p in rational if p.budget is not None and p.learned == mode]
        for selector in sorted({p.selector for p in rows}):
            line = [p for p in rows if p.selector == selector] + ([] if mode else unlimited)
            name = f"selector: {selector}" + (f", {mode}" if mode else "")
            lines[name] = sorted(line, key=lambda p: p.asked.mean)
    if not lines and unlimited:
        lines["all"] = unlimited
    return lines


def _name(p: Point) -> str:
    """A single row's legend entry: its noise or person, its learned judge, its selector."""
    kind = [p.noise] if p.noise else [] if p.judge == "simulated" else [f"person ({p.judge})"]
    return ", ".join([*kind, *([p.learned] if p.learned else []), p.selector])


def study_figure(
    pts: Sequence[Point], levels: Mapping[str, Mapping[str, float]], share: float, modes: Sequence[str]
) -> Figure:
    """The lines of :func:`curve_points`, and every other row (noise, person, an ablation) as a marker."""
    lines = curve_points(pts, modes)
    in_lines = {id(p) for line in lines.values() for p in line}
    series = [Series(name, line) for name, line in lines.items()]
    series += [Series(_name(p), [p], marker="s", linestyle="none") for p in pts if id(p) not in in_lines]
    return draw(series, levels, share)


def draw(series: Sequence[Series], levels: Mapping[str, Mapping[str, float]], share: float) -> Figure:
    """The figure of ``series`` (at least one row), with the demonstrations' levels in the upper panels and
    the episodes to ``share`` of the optimal level in the lower ones."""
    rows = [p for s in series for p in s.rows]
    agents = list(rows[0].final)
    never_y = 1.1 * max(max(p.episodes for p in rows), 1)  # above every episode count a run can reach
    fig = Figure(figsize=(5.0 * len(agents), 7.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(agents), squeeze=False)
    for col, agent in enumerate(agents):
        top, bottom = axes[0, col], axes[1, col]
        never_any = False
        for s in series:
            final = [p.final[agent] for p in s.rows]
            drawn = top.errorbar(
                [p.asked.mean for p in s.rows],
                [f.mean for f in final],
                yerr=[[f.mean - f.low for f in final], [f.high - f.mean for f in final]],
                marker=s.marker,
                linestyle=s.linestyle,
                capsize=3,
                label=s.name,
            )
            colour = drawn.lines[0].get_color()
            reached = [p for p in s.rows if p.reached[agent] is not None]
            never = [p for p in s.rows if p.reached[agent] is None]
            bottom.plot(
                [p.asked.mean for p in reached],
                [p.reached[agent] for p in reached],
                marker=s.marker,
                linestyle=s.linestyle,
                color=colour,
                label=s.name,
                gid="reached",
            )
            if never:
                never_any = True
                bottom.plot(
                    [p.asked.mean for p in never],
                    [never_y] * len(never),
                    marker="x",
                    linestyle="none",
                    color=colour,
                    gid=NEVER,
                )
        if never_any:
            bottom.axhline(never_y, color="grey", linestyle=":", linewidth=1)
            bottom.annotate(
                NEVER, (0.01, never_y), xycoords=("axes fraction", "data"), va="bottom", fontsize=8
            )
        for d, style in (("suboptimal", ":"), ("optimal", "--")):
            top.axhline(
                levels[d][group_of(agent)], color="tab:red", linestyle=style, linewidth=1, label=f"{d} demos"
            )
        top.set_title(f"{agent}: final training return (last {FINAL_EPISODES})")
        bottom.set_title(f"{agent}: episodes to {share:.0%} of the optimal level")
        for ax in (top, bottom):
            ax.set_xscale("log")
            ax.set_xlabel("answers asked per run (mean over seeds)")
            ax.grid(True, alpha=0.3)
        bottom.set_ylabel("training episodes (x on the top line: never reached)")
    # one legend for all panels, below them: inside an axis it covered the points of a 17-row study
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=3, fontsize=8)
    return fig
