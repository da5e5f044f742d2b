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
) -> Figure:
    """The AUVs' paths through the pipe (paper Fig. "Tested trajectories"), one colour per episode/label.

    Circles mark starts, squares the ends of successful episodes and crosses those of terminated ones, so a
    judge sees at once where an episode failed. ``highlight`` names an agent to draw thick.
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
    ax.set_title(title if title is not None else f"Trajectories in {task.name}")
    return fig
