"""The AUVs' paths through the pipe (paper Fig. "Tested trajectories"), one colour per episode or label."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.transforms import offset_copy

from magaisil.data.episode import Episode
from magaisil.envs.geometry import Task
from magaisil.plotting.common import (
    PALETTE,
    REFERENCE_COLOR,
    REFERENCE_LABEL,
    TITLE_Y,
    Episodes,
    agent_style,
    check_agent,
    cycle,
    emphasis,
    items_of,
    new_figure,
    root_figure,
)
from magaisil.plotting.pipe import draw_pipe

SIDESLIP_SHOWN_DEG = 1.5  # heading ticks appear once heading and course differ by more than this somewhere
HEADING_TICK_EVERY = 8  # steps between heading ticks
HEADING_TICK_LENGTH = 5.0  # m


def sideslip_deg(positions: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """Per step, the heading (mean of the step's two ends) minus the course over ground, in degrees [T].

    Zero for the Nomoto model in still water (its path follows the heading); the manoeuvring model skids
    in turns and a current drifts either.
    """
    step = np.diff(np.asarray(positions, dtype=np.float64), axis=0)
    course = np.arctan2(step[:, 1], step[:, 0])
    h = np.asarray(headings, dtype=np.float64)
    mid = h[:-1] + 0.5 * (np.angle(np.exp(1j * (h[1:] - h[:-1]))))
    return np.degrees(np.angle(np.exp(1j * (mid - course))))


def _draw_heading_ticks(ax: Axes, traj, color: str, alpha: float, gid: str) -> None:
    pos, head = np.asarray(traj.positions), np.asarray(traj.headings)
    idx = np.arange(0, len(pos), HEADING_TICK_EVERY)
    ends = pos[idx] + HEADING_TICK_LENGTH * np.stack([np.cos(head[idx]), np.sin(head[idx])], axis=-1)
    segments = np.stack([pos[idx], ends, np.full_like(ends, np.nan)], axis=1).reshape(-1, 2)
    ax.plot(segments[:, 0], segments[:, 1], color=color, lw=0.7, alpha=alpha, zorder=5, gid=gid)


def trajectory_figsize(task: Task) -> tuple[float, float]:
    pts = np.concatenate([task.left_wall, task.right_wall])
    span = pts.max(axis=0) - pts.min(axis=0)
    # The axes get ~9.6 in of the width; ~1.6 in go to title, tick labels and the legend below.
    return 11.0, float(np.clip(9.6 * span[1] / span[0], 1.5, 9.0)) + 1.6


def plot_trajectories(
    task: Task,
    episodes: Episodes,
    *,
    reference: Episode | None = None,
    ax: Axes | None = None,
    title: str | None = None,
    highlight: str | None = None,
    headings: bool | None = None,
) -> Figure:
    """The AUVs' paths through the pipe (paper Fig. "Tested trajectories"), one colour per episode/label.

    Circles mark starts, squares the ends of successful episodes and crosses those of terminated ones, so a
    judge sees at once where an episode failed. ``highlight`` names an agent to draw thick. The path is the
    course over ground; ``headings`` adds ticks along each AUV's heading every few steps, so a skidding
    vehicle's sideslip shows (None: when some episode's sideslip exceeds 1.5 deg, the manoeuvring model's
    turns or a current).
    """
    items = items_of(episodes)
    check_agent(items, highlight, "highlight")
    fig = root_figure(ax) if ax is not None else new_figure(trajectory_figsize(task))
    ax = ax if ax is not None else fig.add_subplot()
    draw_pipe(ax, task)

    if reference is not None:
        for agent, traj in reference.agents.items():
            ax.plot(
                traj.positions[:, 0],
                traj.positions[:, 1],
                color=REFERENCE_COLOR,
                lw=0.9,
                ls=agent_style(reference, agent),
                zorder=3,
                gid=f"reference:{agent}",
            )

    if headings is None:
        headings = any(
            traj.length > 0 and np.abs(sideslip_deg(traj.positions, traj.headings)).max() > SIDESLIP_SHOWN_DEG
            for _, ep in items
            for traj in ep.agents.values()
        )
    any_failed = False
    for (label, ep), color in zip(items, cycle(PALETTE, len(items))):
        end_marker = "s" if ep.success else "X"
        any_failed |= not ep.success
        for agent, traj in ep.agents.items():
            lw, alpha = emphasis(agent, highlight)
            pos = np.asarray(traj.positions)
            ax.plot(
                pos[:, 0],
                pos[:, 1],
                color=color,
                ls=agent_style(ep, agent),
                lw=lw,
                alpha=alpha,
                zorder=4,
                gid=f"path:{label}:{agent}",
            )
            if headings:
                _draw_heading_ticks(ax, traj, color, alpha, f"heading:{label}:{agent}")
            ax.plot(
                pos[0, 0],
                pos[0, 1],
                ls="none",
                marker="o",
                ms=6,
                color=color,
                mec="black",
                mew=0.6,
                alpha=alpha,
                zorder=6,
                gid=f"start:{label}:{agent}",
            )
            ax.plot(
                pos[-1, 0],
                pos[-1, 1],
                ls="none",
                marker=end_marker,
                ms=7,
                color=color,
                mec="black",
                mew=0.6,
                alpha=alpha,
                zorder=6,
                gid=f"end:{label}:{agent}",
            )

    handles: list[Line2D] = []
    if len(items) > 1 or isinstance(episodes, Mapping):
        handles += [
            Line2D([], [], color=c, lw=2.5, label=lab)
            for (lab, _), c in zip(items, cycle(PALETTE, len(items)))
        ]
    handles += [
        Line2D([], [], color="black", ls="-", label="leader"),
        Line2D([], [], color="black", ls="--", label="follower"),
    ]
    if reference is not None:
        handles.append(Line2D([], [], color=REFERENCE_COLOR, lw=0.9, label=REFERENCE_LABEL))
    if headings:
        handles.append(Line2D([], [], color="black", lw=0.7, label="heading (ticks); path = course"))
    handles += [
        Line2D([], [], ls="none", marker="o", color="white", mec="black", label="start"),
        Line2D([], [], ls="none", marker="s", color="white", mec="black", label="end"),
    ]
    if any_failed:
        handles.append(
            Line2D([], [], ls="none", marker="X", color="white", mec="black", label="end (terminated)")
        )
    handles.append(Line2D([], [], ls="none", marker="*", ms=12, color="gold", mec="black", label="goal"))
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, 0.0),
        bbox_transform=offset_copy(ax.transAxes, fig=fig, y=-30, units="points"),
        ncol=min(len(handles), 8),
        fontsize="small",
        frameon=False,
    )
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title if title is not None else f"Trajectories in {task.name}", y=TITLE_Y)
    return fig
