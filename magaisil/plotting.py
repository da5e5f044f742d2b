"""Every picture of the project: trajectories, the paper's time series, learning curves and env frames.

Training, evaluation, the human trainer's review page and reports all draw through this one module, so
an episode looks the same wherever it is judged. Figures are built on :class:`matplotlib.figure.Figure`
with an Agg canvas and never touch ``pyplot``: plots are made from training threads and a web server,
where pyplot's global state and GUI backends are unsafe.

Conventions shared by all plots: the demonstration (``reference``) is a thin red line, as in the paper's
figures; leaders are solid lines and followers dashed; colour tells episodes (or labels) apart, and red is
never used for anything but demonstrations and the demonstration levels of the learning curves.
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import threading
import uuid
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from statistics import NormalDist
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon
from matplotlib.transforms import offset_copy

from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.envs.geometry import Task

__all__ = [
    "QUANTITIES",
    "mean_confidence_interval",
    "plot_episode_panel",
    "plot_learning_curves",
    "plot_time_series",
    "plot_trajectories",
    "render_frame",
    "save_figure",
    "t_quantile",
]

# Guide values of the evaluation metrics (paper Sec. Evaluation Metrics; conf/env/default.yaml `reward`).
SAFE_WALL_DISTANCE = 17.3  # m, the wall distance r_L and r_F^a reward most
FOLLOW_DISTANCE = 18.0  # m, the leader-follower distance r_F^c rewards most
MAX_STEP_REWARD = 1.0  # the best evaluation reward of one step, for the leader and the follower alike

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
_GUIDES = {
    "wall_distance": (SAFE_WALL_DISTANCE, f"safe distance {SAFE_WALL_DISTANCE:g} m"),
    "leader_distance": (FOLLOW_DISTANCE, f"follow distance {FOLLOW_DISTANCE:g} m"),
    "heading_deviation": (0.0, "0 deg"),
    "eval_reward": (MAX_STEP_REWARD, f"maximum {MAX_STEP_REWARD:g} per step"),
}

REFERENCE_COLOR = "red"
REFERENCE_LABEL = "demonstration"
# tab10 without red (reserved for demonstrations) and grey (the obstacles' colour).
PALETTE = (
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:olive",
    "tab:cyan",
)
FOLLOWER_STYLES: tuple[Any, ...] = ("--", "-.", ":", (0, (5, 1, 1, 1, 1, 1)))
WALL_COLOR = "black"
OBSTACLE_FACE, OBSTACLE_EDGE = "0.6", "0.25"
DEFAULT_DPI = 150

Episodes = Sequence[Episode] | Mapping[str, Episode] | Episode


# ---------------------------------------------------------------------------------------------- statistics


def _two_sided_t_cdf(t: float, df: int) -> float:
    """P(|T| <= t) for Student's t with integer ``df``, by the exact finite series (A&S 26.7.3/4)."""
    theta = math.atan(t / math.sqrt(df))
    s, c2 = math.sin(theta), math.cos(theta) ** 2
    if df % 2 == 1:
        if df == 1:
            return 2.0 * theta / math.pi
        term, total = 1.0, 1.0
        for k in range(1, (df - 3) // 2 + 1):
            term *= c2 * (2 * k) / (2 * k + 1)
            total += term
        return 2.0 / math.pi * (theta + s * math.sqrt(c2) * total)
    term, total = 1.0, 1.0
    for k in range(1, (df - 2) // 2 + 1):
        term *= c2 * (2 * k - 1) / (2 * k)
        total += term
    return s * total


@lru_cache(maxsize=1024)
def t_quantile(q: float, df: int) -> float:
    """The ``q`` quantile of Student's t with ``df`` degrees of freedom (scipy's ``t.ppf``), to ~1e-10.

    Exact series inverted by bisection up to 200 degrees of freedom; beyond, the Cornish-Fisher expansion
    (A&S 26.7.5), whose error there is below 1e-9. scipy is not a dependency of this project.
    """
    if not 0.0 < q < 1.0:
        raise ValueError(f"quantile q must lie in (0, 1), got {q}")
    if int(df) != df or df < 1:
        raise ValueError(f"df must be an integer >= 1, got {df}")
    df = int(df)
    if q == 0.5:
        return 0.0
    if q < 0.5:
        return -t_quantile(1.0 - q, df)
    if df > 200:
        x = NormalDist().inv_cdf(q)
        g1 = (x**3 + x) / 4
        g2 = (5 * x**5 + 16 * x**3 + 3 * x) / 96
        g3 = (3 * x**7 + 19 * x**5 + 17 * x**3 - 15 * x) / 384
        g4 = (79 * x**9 + 776 * x**7 + 1482 * x**5 - 1920 * x**3 - 945 * x) / 92160
        return x + g1 / df + g2 / df**2 + g3 / df**3 + g4 / df**4
    target = 2.0 * q - 1.0
    lo, hi = 0.0, 1.0
    while _two_sided_t_cdf(hi, df) < target:
        lo, hi = hi, 2.0 * hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _two_sided_t_cdf(mid, df) < target:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return 0.5 * (lo + hi)


def mean_confidence_interval(
    values: np.ndarray, confidence: float = 0.95, axis: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and Student-t confidence bounds along ``axis`` (e.g. over seeds), ignoring NaN entries.

    With one sample the band has zero width (there is no spread to estimate, and a NaN band would hide the
    curve); with none the result is NaN. 1-D input gives numpy scalars.
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    v = np.moveaxis(np.asarray(values, dtype=np.float64), axis, 0)
    valid = ~np.isnan(v)
    n = valid.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(valid, v, 0.0).sum(axis=0) / n
        dev = np.where(valid, v - mean, 0.0)
        var = np.where(n > 1, (dev**2).sum(axis=0) / np.maximum(n - 1, 1), 0.0)
        sem = np.sqrt(var / np.maximum(n, 1))
    q = 0.5 * (1.0 + confidence)
    tq = np.zeros(np.shape(n))
    for count in np.unique(n[n > 1]):
        tq[n == count] = t_quantile(q, int(count) - 1)
    half = np.where(n > 0, tq * sem, np.nan)
    mean = np.where(n > 0, mean, np.nan)
    return mean[()], (mean - half)[()], (mean + half)[()]


def _moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over ``window`` entries along the last axis; shorter windows at the start, NaN-aware."""
    if window <= 1:
        return x
    valid = ~np.isnan(x)
    csum = np.cumsum(np.where(valid, x, 0.0), axis=-1)
    ccount = np.cumsum(valid, axis=-1)
    pad = [(0, 0)] * (x.ndim - 1) + [(window, 0)]
    csum_p, ccount_p = np.pad(csum, pad), np.pad(ccount, pad)
    total = csum - csum_p[..., : x.shape[-1]]
    count = ccount - ccount_p[..., : x.shape[-1]]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / count, np.nan)


# ------------------------------------------------------------------------------------------------- helpers


def _new_figure(figsize: tuple[float, float]) -> Figure:
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _root_figure(ax: Axes) -> Figure:
    fig = ax.figure
    while not isinstance(fig, Figure):
        fig = fig.figure
    return fig


def _items(episodes: Episodes) -> list[tuple[str, Episode]]:
    """(label, episode) pairs: dict keys, or ``episode N`` for a sequence or a single episode."""
    if isinstance(episodes, Episode):
        items = [(f"episode {episodes.episode}", episodes)]
    elif isinstance(episodes, Mapping):
        items = [(str(k), v) for k, v in episodes.items()]
    else:
        items = [(f"episode {ep.episode}", ep) for ep in episodes]
    if not items:
        raise ValueError("no episodes to plot")
    for label, ep in items:
        if not isinstance(ep, Episode) or not ep.agents:
            raise ValueError(f"{label!r} is not an Episode with at least one agent, got {type(ep).__name__}")
    return items


def _agent_style(episode: Episode, agent: str) -> Any:
    """Solid for leaders; followers dashed, each further follower with its own dash pattern."""
    if episode.agents[agent].group == "leader":
        return "-"
    followers = [n for n, t in episode.agents.items() if t.group != "leader"]
    return FOLLOWER_STYLES[followers.index(agent) % len(FOLLOWER_STYLES)]


def _check_agent(items: list[tuple[str, Episode]], agent: str | None, what: str) -> None:
    if agent is not None and not any(agent in ep.agents for _, ep in items):
        names = sorted({n for _, ep in items for n in ep.agents})
        raise ValueError(f"{what} {agent!r} is in none of the episodes; their agents are {names}")


def _emphasis(agent: str, highlight: str | None) -> tuple[float, float]:
    """(line width, alpha): the highlighted agent stands out, the others recede."""
    if highlight is None:
        return 1.6, 1.0
    return (2.8, 1.0) if agent == highlight else (1.0, 0.45)


# ------------------------------------------------------------------------------------------- trajectories


def _draw_task(ax: Axes, task: Task) -> None:
    ax.plot(task.left_wall[:, 0], task.left_wall[:, 1], color=WALL_COLOR, lw=1.5, gid="wall:left")
    ax.plot(task.right_wall[:, 0], task.right_wall[:, 1], color=WALL_COLOR, lw=1.5, gid="wall:right")
    cap = np.stack([task.left_wall[0], task.right_wall[0]])
    ax.plot(cap[:, 0], cap[:, 1], color=WALL_COLOR, lw=1.5, gid="wall:cap")
    for k, obstacle in enumerate(task.obstacles):
        ax.add_patch(
            Polygon(
                obstacle.corners(),
                closed=True,
                facecolor=OBSTACLE_FACE,
                edgecolor=OBSTACLE_EDGE,
                lw=0.8,
                gid=f"obstacle:{k}",
            )
        )
    ax.plot(
        task.goal[0],
        task.goal[1],
        ls="none",
        marker="*",
        ms=15,
        color="gold",
        mec="black",
        mew=0.8,
        zorder=5,
        gid="goal",
    )


def _trajectory_figsize(task: Task) -> tuple[float, float]:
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
    items = _items(episodes)
    _check_agent(items, highlight, "highlight")
    fig = _root_figure(ax) if ax is not None else _new_figure(_trajectory_figsize(task))
    ax = ax if ax is not None else fig.add_subplot()
    _draw_task(ax, task)

    if reference is not None:
        for agent, traj in reference.agents.items():
            ax.plot(
                traj.positions[:, 0],
                traj.positions[:, 1],
                color=REFERENCE_COLOR,
                lw=0.9,
                ls=_agent_style(reference, agent),
                zorder=3,
                gid=f"reference:{agent}",
            )

    any_failed = False
    for (label, ep), color in zip(items, _cycle(PALETTE, len(items))):
        end_marker = "s" if ep.success else "X"
        any_failed |= not ep.success
        for agent, traj in ep.agents.items():
            lw, alpha = _emphasis(agent, highlight)
            pos = np.asarray(traj.positions)
            ax.plot(
                pos[:, 0],
                pos[:, 1],
                color=color,
                ls=_agent_style(ep, agent),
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
            for (lab, _), c in zip(items, _cycle(PALETTE, len(items)))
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


def _cycle(colors: Sequence[str], n: int) -> list[str]:
    return [colors[i % len(colors)] for i in range(n)]


# -------------------------------------------------------------------------------------------- time series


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
        _check_agent(items, name, "agent")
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
                ls=_agent_style(reference, name),
                label=f"{REFERENCE_LABEL} {name}" if n_agents > 1 else REFERENCE_LABEL,
                gid=f"reference:{name}",
            )
    for (label, ep), color in zip(items, _cycle(PALETTE, len(items))):
        for name in chosen(ep):
            values = _series(ep.agents[name], quantity)
            lw, alpha = _emphasis(name, highlight)
            ax.plot(
                np.arange(len(values)),
                values,
                color=color,
                ls=_agent_style(ep, name),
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
    value, guide_label = _GUIDES[quantity]
    ax.axhline(value, color="0.35", ls=":", lw=1.0, label=guide_label, gid="guide")
    ax.set_xlabel("env step")
    ax.set_ylabel(_Y_LABELS[quantity])
    if title is None:
        title = _TITLES[quantity] + (f": {', '.join(agents)}" if agents else "")
    ax.set_title(title)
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
    items = _items(episodes)
    fig = _root_figure(ax) if ax is not None else _new_figure((8.0, 4.0))
    ax = ax if ax is not None else fig.add_subplot()
    _draw_series(ax, items, quantity, None if agent is None else [agent], reference, highlight, title)
    return fig


def plot_episode_panel(
    task: Task, episode: Episode, *, reference: Episode | None = None, agent: str | None = None
) -> Figure:
    """The picture a human trainer judges: trajectory on top, the paper's four time series below.

    Panels: leader and follower wall distance, leader-follower distance, follower heading deviation, each
    against the demonstration in red when ``reference`` is given. ``agent`` (the one being judged) is
    drawn thick everywhere and named in the title.
    """
    items = _items(episode)
    _check_agent(items, agent, "agent")
    _, traj_h = _trajectory_figsize(task)
    fig = _new_figure((12.0, traj_h + 7.0))
    grid = fig.add_gridspec(3, 2, height_ratios=[traj_h, 3.5, 3.5])
    label = items[0][0]
    plot_trajectories(
        task,
        episode,
        reference=reference,
        ax=fig.add_subplot(grid[0, :]),
        highlight=agent,
        title=f"Trajectories in {task.name}",
    )
    leaders = [n for n, t in episode.agents.items() if t.group == "leader"]
    followers = [n for n, t in episode.agents.items() if t.group != "leader"]
    ax_lw, ax_fw = fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])
    ax_g, ax_a = fig.add_subplot(grid[2, 0]), fig.add_subplot(grid[2, 1])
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
    fig.suptitle(f"{head}{judged}\nevaluation return: {returns}", fontsize="large")
    return fig


# -------------------------------------------------------------------------------------------- learning curves


def plot_learning_curves(
    curves: Mapping[str, np.ndarray],
    *,
    agent_label: str,
    levels: Mapping[str, float] | None = None,
    confidence: float = 0.95,
    smooth: int = 1,
    ax: Axes | None = None,
) -> Figure:
    """Mean evaluation return over seeds with a Student-t band per algorithm (paper Fig. "Learning curve").

    ``curves[algo]`` is (n_seeds, n_episodes), NaN where a seed has no value (runs of unequal length);
    a 1-D array is one seed. ``smooth`` > 1 applies a trailing moving average to each seed before the
    statistics. ``levels`` draws red horizontal lines, e.g. the returns of the demonstrations.
    """
    if not curves:
        raise ValueError("no learning curves to plot")
    if smooth < 1:
        raise ValueError(f"smooth must be a window of >= 1 episodes, got {smooth}")
    fig = _root_figure(ax) if ax is not None else _new_figure((8.0, 4.8))
    ax = ax if ax is not None else fig.add_subplot()
    for (algo, raw), color in zip(curves.items(), _cycle(PALETTE, len(curves))):
        data = np.asarray(raw, dtype=np.float64)
        data = data[None] if data.ndim == 1 else data
        if data.ndim != 2 or data.shape[1] == 0 or data.shape[0] == 0:
            raise ValueError(
                f"curves[{algo!r}] must be (n_seeds, n_episodes) with both > 0, got {np.shape(raw)}"
            )
        mean, low, high = mean_confidence_interval(_moving_average(data, smooth), confidence, axis=0)
        x = np.arange(data.shape[1])
        ax.fill_between(x, low, high, color=color, alpha=0.22, lw=0, gid=f"band:{algo}")
        ax.plot(x, mean, color=color, lw=2.0, label=f"{algo} (n={data.shape[0]})", gid=f"mean:{algo}")
    for (name, value), style in zip(
        (levels or {}).items(), _cycle(("--", ":", "-.", "-"), len(levels or {}))
    ):
        ax.axhline(
            float(value),
            color=REFERENCE_COLOR,
            lw=1.3,
            ls=style,
            label=f"{name} ({value:.1f})",
            gid=f"level:{name}",
        )
    ax.set_xlabel("training episode")
    ax.set_ylabel("cumulative evaluation reward")
    ax.set_title(f"Learning curve: {agent_label}")
    ax.grid(alpha=0.3)
    smoothing = f", {smooth}-episode moving average" if smooth > 1 else ""
    ax.legend(
        fontsize="small", title=f"mean over seeds, {confidence:.0%} CI{smoothing}", title_fontsize="small"
    )
    return fig


# ------------------------------------------------------------------------------------------------- output


def save_figure(fig: Figure, path: str | Path, *, dpi: int = DEFAULT_DPI) -> Path:
    """Write ``fig`` as PNG to ``path`` (parents created) and close it; returns the path.

    The file is written next to its destination and renamed into place, so a web page polling the path
    never serves a half-written image.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # Not mkstemp: its 0600 mode would hide the image from a web server running as another user.
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    try:
        with open(tmp, "xb") as fh:
            fig.savefig(fh, format="png", dpi=dpi)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        _close(fig)
    return path


def _close(fig: Figure) -> None:
    """Release a figure; pyplot only needs telling when the caller made the figure through pyplot."""
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot is not None and getattr(fig.canvas, "manager", None) is not None:
        pyplot.close(fig)
    fig.clear()


# --------------------------------------------------------------------------------------------- env frames

LEADER_COLOR, FOLLOWER_COLOR = "tab:orange", "tab:blue"
WATER_COLOR, LAND_COLOR = "#dcebf5", "#efeae0"
_FRAME_DPI = 100
_FRAME_CACHE_SIZE = 8
_frame_cache: OrderedDict[tuple[Any, ...], _FrameCanvas] = OrderedDict()
_frame_cache_lock = threading.Lock()


class _FrameCanvas:
    """A figure with the static task drawn once and saved as a bitmap; each frame blits AUVs onto it."""

    def __init__(self, task: Task, width: int, height: int) -> None:
        self.lock = threading.Lock()
        self.width, self.height = width, height
        self.fig = Figure(
            figsize=(width / _FRAME_DPI, height / _FRAME_DPI), dpi=_FRAME_DPI, facecolor=LAND_COLOR
        )
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes((0.0, 0.0, 1.0, 1.0))
        self.ax.set_axis_off()
        self.ax.set_facecolor(LAND_COLOR)
        pipe = np.concatenate([task.left_wall, task.right_wall[::-1]])
        self.ax.add_patch(Polygon(pipe, closed=True, facecolor=WATER_COLOR, edgecolor="none"))
        for k, obstacle in enumerate(task.obstacles):
            self.ax.add_patch(
                Polygon(
                    obstacle.corners(),
                    closed=True,
                    facecolor=OBSTACLE_FACE,
                    edgecolor=OBSTACLE_EDGE,
                    lw=0.6,
                    gid=f"obstacle:{k}",
                )
            )
        for wall in (task.left_wall, task.right_wall, np.stack([task.left_wall[0], task.right_wall[0]])):
            self.ax.plot(wall[:, 0], wall[:, 1], color=WALL_COLOR, lw=1.2)
        self.ax.plot(
            task.goal[0], task.goal[1], ls="none", marker="*", ms=9, color="gold", mec="black", mew=0.5
        )
        pts = np.concatenate([task.left_wall, task.right_wall])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        center, span = (lo + hi) / 2, (hi - lo) * 1.04
        aspect = width / height
        span = np.array([max(span[0], span[1] * aspect), max(span[1], span[0] / aspect)])
        self.ax.set_xlim(center[0] - span[0] / 2, center[0] + span[0] / 2)
        self.ax.set_ylim(center[1] - span[1] / 2, center[1] + span[1] / 2)
        # AUV glyphs are drawn in data units; about 3% of the view keeps them visible in a long pipe.
        self.size = max(4.0, 0.03 * float(span[0]))
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)
        self.glyphs: list[Polygon] = []

    def render(self, positions: np.ndarray, headings: np.ndarray) -> np.ndarray:
        base = np.array([[1.0, 0.0], [-0.6, 0.5], [-0.6, -0.5]]) * self.size
        while len(self.glyphs) < len(positions):
            glyph = Polygon(base, closed=True, edgecolor="black", lw=0.6, animated=True)
            self.ax.add_patch(glyph)
            self.glyphs.append(glyph)
        self.canvas.restore_region(self.background)
        for k, (pos, heading) in enumerate(zip(positions, headings)):
            c, s = math.cos(float(heading)), math.sin(float(heading))
            glyph = self.glyphs[k]
            glyph.set_xy(base @ np.array([[c, s], [-s, c]]) + pos)
            glyph.set_facecolor(LEADER_COLOR if k == 0 else FOLLOWER_COLOR)
            self.ax.draw_artist(glyph)
        rgba = np.asarray(self.canvas.buffer_rgba())
        frame = np.zeros((self.height, self.width, 3), dtype=np.uint8)
        h, w = min(self.height, rgba.shape[0]), min(self.width, rgba.shape[1])
        frame[:h, :w] = rgba[:h, :w, :3]
        return frame


def _task_key(task: Task, width: int, height: int) -> tuple[Any, ...]:
    """Content fingerprint: two tasks share a cached canvas only if they draw the same picture."""
    digest = hashlib.sha1()
    for arr in (task.left_wall, task.right_wall, task.goal, *(o.corners() for o in task.obstacles)):
        digest.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    return task.name, width, height, digest.hexdigest()


def render_frame(
    task: Task, positions: np.ndarray, headings: np.ndarray, *, width: int = 480, height: int = 360
) -> np.ndarray:
    """RGB frame (height, width, 3) uint8 of the whole task with the AUVs as oriented triangles.

    Row 0 of ``positions`` (A, 2) / ``headings`` (A,) is the leader (orange), the rest followers (blue),
    the env's agent order. The static pipe is rendered once per task and size and reused, so a frame
    costs a blit; callers from several threads are serialised per cached canvas.
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    headings = np.asarray(headings, dtype=np.float64).reshape(-1)
    if len(positions) != len(headings):
        raise ValueError(
            f"positions {positions.shape} and headings {headings.shape} must describe the same AUVs"
        )
    if width < 8 or height < 8:
        raise ValueError(f"frame must be at least 8x8 pixels, got {width}x{height}")
    key = _task_key(task, int(width), int(height))
    with _frame_cache_lock:
        entry = _frame_cache.pop(key, None)
        if entry is None:
            entry = _FrameCanvas(task, int(width), int(height))
        _frame_cache[key] = entry
        while len(_frame_cache) > _FRAME_CACHE_SIZE:
            _frame_cache.popitem(last=False)
    with entry.lock:
        return entry.render(positions, headings)
