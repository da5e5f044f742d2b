"""What every figure shares: the colour conventions, an Agg figure without pyplot, episode labels, saving.

Figures are built on :class:`matplotlib.figure.Figure` with an Agg canvas and never touch ``pyplot``: plots
are made from training threads and a web server, where pyplot's global state and GUI backends are unsafe.
The demonstration (``reference``) is a thin red line, as in the paper's figures; leaders are solid lines
and followers dashed; colour tells episodes (or labels) apart, and red is never used for anything but
demonstrations and the demonstration levels of the learning curves.

matplotlib's font fallback is silenced below ERROR: a font cache written by another matplotlib install (a
distribution's build that leaves out the bundled STIX and Computer Modern fonts shares the cache file's
name) lacks the mathtext fonts that log-scale tick labels ask for, and each process then logs ~20
``findfont: Font family ... not found. Falling back to DejaVu Sans`` warnings, onto an app's stdout through
Hydra's console handler, among the results. The fallback is what is drawn either way.
"""

from __future__ import annotations

import logging
import os
import sys
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from magaisil.data.episode import Episode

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
DEFAULT_DPI = 150
# Axes titles sit at the top of their axes, which carry no ticks there. Given explicitly, matplotlib skips
# searching every tick label's box for a clash at each draw: ~30 % of an episode panel's rendering, measured.
TITLE_Y = 1.0
FONT_LOGGER = "matplotlib.font_manager"
logging.getLogger(FONT_LOGGER).setLevel(logging.ERROR)

Episodes = Sequence[Episode] | Mapping[str, Episode] | Episode


def new_figure(figsize: tuple[float, float], layout: str | None = "constrained") -> Figure:
    """A pyplot-free figure; ``layout=None`` for a figure that places its axes itself (no layout pass)."""
    fig = Figure(figsize=figsize, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def root_figure(ax: Axes) -> Figure:
    fig = ax.figure
    while not isinstance(fig, Figure):
        fig = fig.figure
    return fig


def cycle(colors: Sequence[str], n: int) -> list[str]:
    return [colors[i % len(colors)] for i in range(n)]


def items_of(episodes: Episodes) -> list[tuple[str, Episode]]:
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


def agent_style(episode: Episode, agent: str) -> Any:
    """Solid for leaders; followers dashed, each further follower with its own dash pattern."""
    if episode.agents[agent].group == "leader":
        return "-"
    followers = [n for n, t in episode.agents.items() if t.group != "leader"]
    return FOLLOWER_STYLES[followers.index(agent) % len(FOLLOWER_STYLES)]


def check_agent(items: list[tuple[str, Episode]], agent: str | None, what: str) -> None:
    if agent is not None and not any(agent in ep.agents for _, ep in items):
        names = sorted({n for _, ep in items for n in ep.agents})
        raise ValueError(f"{what} {agent!r} is in none of the episodes; their agents are {names}")


def emphasis(agent: str, highlight: str | None) -> tuple[float, float]:
    """(line width, alpha): the highlighted agent stands out, the others recede."""
    if highlight is None:
        return 1.6, 1.0
    return (2.8, 1.0) if agent == highlight else (1.0, 0.45)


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
