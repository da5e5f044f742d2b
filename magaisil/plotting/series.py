"""The paper's time series per env step (wall distance, g_F, a_F) and the panel a human trainer judges."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from magaisil.data.episode import AgentTrajectory, Episode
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
from magaisil.plotting.pipe import guides
from magaisil.plotting.trajectories import plot_trajectories, trajectory_figsize

QUANTITIES = ("wall_distance", "leader_distance", "heading_deviation", "eval_reward")
_Y_LABELS = {
    "wall_distance": "distance to wall $d$ (m)",
    "leader_distance": "leader-follower distance $g_F$ (m)",
    "heading_deviation": "heading deviation $a_F$ (deg)",
    "eval_reward": "evaluation reward per step",
}
_TITLES = {
    "wall_distance": "Distance to the wall",
    "leader_distance": "Distance between leader and follower",
    "heading_deviation": "Heading deviation of the follower",
    "eval_reward": "Evaluation reward",
}


def _series(traj: AgentTrajectory, quantity: str) -> np.ndarray | None:
    if quantity == "eval_reward":
        return np.asarray(traj.eval_rewards, dtype=np.float64)
    values = getattr(traj, quantity)
    if values is None:
        return None
    values = np.asarray(values, dtype=np.float64)
    return np.degrees(values) if quantity == "heading_deviation" else values


def _draw_series(
    ax: Axes,
    items: list[tuple[str, Episode]],
    quantity: str,
    agents: Sequence[str] | None,
    reference: Episode | None,
    highlight: str | None,
    title: str | None,
) -> None:
    """Draw ``quantity`` of ``agents`` (None: every agent that records it) of each episode into ``ax``."""
    if quantity not in QUANTITIES:
        raise ValueError(f"unknown quantity {quantity!r}; allowed quantities are {list(QUANTITIES)}")
    for name in agents or ():
        check_agent(items, name, "agent")
        for _, ep in items:
            if name in ep.agents and _series(ep.agents[name], quantity) is None:
                raise ValueError(f"{quantity} is recorded for followers only, not for {name!r}")

    def chosen(ep: Episode) -> list[str]:
        names = ep.agents if agents is None else [n for n in agents if n in ep.agents]
        return [n for n in names if _series(ep.agents[n], quantity) is not None]

    n_agents = len({n for _, ep in items for n in chosen(ep)})
    drawn = 0
    if reference is not None:
        for name in chosen(reference):
            values = _series(reference.agents[name], quantity)
            ax.plot(
                np.arange(len(values)),
                values,
                color=REFERENCE_COLOR,
                lw=1.0,
                ls=agent_style(reference, name),
                label=f"{REFERENCE_LABEL} {name}" if n_agents > 1 else REFERENCE_LABEL,
                gid=f"reference:{name}",
            )
    for (label, ep), color in zip(items, cycle(PALETTE, len(items))):
        for name in chosen(ep):
            values = _series(ep.agents[name], quantity)
            lw, alpha = emphasis(name, highlight)
            ax.plot(
                np.arange(len(values)),
                values,
                color=color,
                ls=agent_style(ep, name),
                lw=lw,
                alpha=alpha,
                label=f"{label} {name}" if n_agents > 1 else label,
                gid=f"series:{label}:{name}",
            )
            drawn += 1
    if drawn == 0:
        raise ValueError(
            f"none of the episodes records {quantity} for agent(s) {list(agents or []) or 'any'}"
        )
    value, guide_label = guides()[quantity]
    ax.axhline(value, color="0.35", ls=":", lw=1.0, label=guide_label, gid="guide")
    ax.set_xlabel("env step")
    ax.set_ylabel(_Y_LABELS[quantity])
    if title is None:
        title = _TITLES[quantity] + (f": {', '.join(agents)}" if agents else "")
    ax.set_title(title, y=TITLE_Y)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")


def plot_time_series(
    episodes: Episodes,
    *,
    quantity: str,
    agent: str | None = None,
    reference: Episode | None = None,
    ax: Axes | None = None,
    title: str | None = None,
    highlight: str | None = None,
) -> Figure:
    """One evaluation quantity per env step (paper Figs. of wall distance, g_F, a_F), for one or all agents.

    ``quantity`` is one of :data:`QUANTITIES`; ``heading_deviation`` is shown in degrees. With ``agent=None``
    every agent that records the quantity is drawn (followers only for g_F and a_F). A dotted grey guide
    marks the value the evaluation reward favours (17.3 m, 18 m, 0 deg, 1 per step).
    """
    if quantity not in QUANTITIES:
        raise ValueError(f"unknown quantity {quantity!r}; allowed quantities are {list(QUANTITIES)}")
    items = items_of(episodes)
    fig = root_figure(ax) if ax is not None else new_figure((8.0, 4.0))
    ax = ax if ax is not None else fig.add_subplot()
    _draw_series(ax, items, quantity, None if agent is None else [agent], reference, highlight, title)
    return fig


def plot_episode_panel(
    task: Task,
    episode: Episode,
    *,
    reference: Episode | None = None,
    agent: str | None = None,
    show_returns: bool = True,
) -> Figure:
    """The picture a human trainer judges: trajectory on top, the paper's four time series below.

    Panels: leader and follower wall distance, leader-follower distance, follower heading deviation, each
    against the demonstration in red when ``reference`` is given. ``agent`` (the one being judged) is
    drawn thick everywhere and named in the title. ``show_returns=False`` leaves the evaluation returns
    (the paper's test metric) out of the title: what the paper's trainer judges from is the picture.
    """
    items = items_of(episode)
    check_agent(items, agent, "agent")
    fig, (ax_t, ax_lw, ax_fw, ax_g, ax_a) = _panel_axes(task, two_line_title=show_returns)
    label = items[0][0]
    plot_trajectories(
        task,
        episode,
        reference=reference,
        ax=ax_t,
        highlight=agent,
        title=f"Trajectories in {task.name}",
    )
    leaders = [n for n, t in episode.agents.items() if t.group == "leader"]
    followers = [n for n, t in episode.agents.items() if t.group != "leader"]
    panels = [
        (ax_lw, "wall_distance", leaders, "Leader distance to the wall"),
        (ax_fw, "wall_distance", followers, "Follower distance to the wall"),
        (ax_g, "leader_distance", followers, "Distance between leader and follower"),
        (ax_a, "heading_deviation", followers, "Heading deviation of the follower"),
    ]
    for ax, quantity, names, panel_title in panels:
        if names:
            _draw_series(ax, [(label, episode)], quantity, names, reference, agent, panel_title)
        else:
            ax.set_axis_off()
    returns = ", ".join(f"{n} {r:.1f}" for n, r in episode.eval_returns().items())
    head = f"{task.name}, {label}: {episode.end_reason} after {episode.length} steps"
    judged = f"   |   judging {agent}" if agent is not None else ""
    title = f"{head}{judged}\nevaluation return: {returns}" if show_returns else f"{head}{judged}"
    fig.suptitle(title, fontsize="large", y=1.0 - 0.1 / fig.get_figheight(), va="top")
    return fig


# The panel's fixed layout, in inches: margins for the title lines, tick labels and axis labels, and a gap
# under the trajectories for their legend. The training loop draws a panel every ``plot_every`` episodes for
# each seed of a batch. A constrained layout finds the same boxes again for every picture: measured in
# alternation, it took 1.35x this layout's time at 150 dpi, and 1.8x the training plots' (100 dpi, fixed
# layout). benchmarks/panel_speed.py times a panel.
_LEFT, _RIGHT, _MIDDLE = 0.85, 0.2, 0.95  # left margin, right margin, gap between the two columns
_TITLE_LINE, _AXES_TITLE, _BELOW = 0.25, 0.35, 0.55  # a suptitle line, an axes title, x ticks + label
_LEGEND = 0.4  # the trajectories' legend, 30 pt under their axes (over their x label)
_ROW = 3.5  # each row of time series, its title and x label included


def _panel_axes(task: Task, two_line_title: bool) -> tuple[Figure, list[Axes]]:
    """The figure and its five axes: the trajectories on top, the four time series in a 2 x 2 grid."""
    _, traj_h = trajectory_figsize(task)
    box_h = traj_h - 1.6  # the trajectories' axes box (trajectory_figsize adds 1.6 in around it)
    top = 0.05 + _TITLE_LINE * (2 if two_line_title else 1)
    height = top + _AXES_TITLE + box_h + _BELOW + _LEGEND + 2 * _ROW
    width = 12.0
    fig = new_figure((width, height), layout=None)

    def rect(left: float, y_top: float, w: float, h: float) -> list[float]:  # inches from the top left
        return [left / width, 1.0 - (y_top + h) / height, w / width, h / height]

    y = top + _AXES_TITLE
    axes = [fig.add_axes(rect(_LEFT, y, width - _LEFT - _RIGHT, box_h))]
    y += box_h + _BELOW + _LEGEND
    col_w = (width - _LEFT - _RIGHT - _MIDDLE) / 2
    for _ in range(2):
        y += _AXES_TITLE
        h = _ROW - _AXES_TITLE - _BELOW
        axes += [
            fig.add_axes(rect(_LEFT, y, col_w, h)),
            fig.add_axes(rect(_LEFT + col_w + _MIDDLE, y, col_w, h)),
        ]
        y += h + _BELOW
    return fig, axes
