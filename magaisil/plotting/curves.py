"""Learning curves: mean evaluation return over seeds with a Student-t band (paper Fig. "Learning curve")."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from magaisil.plotting.common import PALETTE, REFERENCE_COLOR, TITLE_Y, cycle, new_figure, root_figure
from magaisil.plotting.stats import mean_confidence_interval, moving_average


def plot_learning_curves(
    curves: Mapping[str, np.ndarray],
    *,
    agent_label: str,
    levels: Mapping[str, float] | None = None,
    confidence: float = 0.95,
    smooth: int = 1,
    swaps: Sequence[int] = (),
    ax: Axes | None = None,
) -> Figure:
    """Mean evaluation return over seeds with a Student-t band per algorithm (paper Fig. "Learning curve").

    ``curves[algo]`` is (n_seeds, n_episodes), NaN where a seed has no value (runs of unequal length);
    a 1-D array is one seed. ``smooth`` > 1 applies a trailing moving average to each seed before the
    statistics. ``levels`` draws red horizontal lines, e.g. the returns of the demonstrations; ``swaps``
    marks the episodes where the trainer's pool replaced the demonstrations. The legend claims a confidence
    interval only where some curve has more than one seed (a single run's has none).
    """
    if not curves:
        raise ValueError("no learning curves to plot")
    if smooth < 1:
        raise ValueError(f"smooth must be a window of >= 1 episodes, got {smooth}")
    fig = root_figure(ax) if ax is not None else new_figure((8.0, 4.8))
    ax = ax if ax is not None else fig.add_subplot()
    seeds = []
    for (algo, raw), color in zip(curves.items(), cycle(PALETTE, len(curves))):
        data = np.asarray(raw, dtype=np.float64)
        data = data[None] if data.ndim == 1 else data
        if data.ndim != 2 or data.shape[1] == 0 or data.shape[0] == 0:
            raise ValueError(
                f"curves[{algo!r}] must be (n_seeds, n_episodes) with both > 0, got {np.shape(raw)}"
            )
        seeds.append(data.shape[0])
        mean, low, high = mean_confidence_interval(moving_average(data, smooth), confidence, axis=0)
        x = np.arange(data.shape[1])
        ax.fill_between(x, low, high, color=color, alpha=0.22, lw=0, gid=f"band:{algo}")
        ax.plot(x, mean, color=color, lw=2.0, label=f"{algo} (n={data.shape[0]})", gid=f"mean:{algo}")
    for (name, value), style in zip((levels or {}).items(), cycle(("--", ":", "-.", "-"), len(levels or {}))):
        ax.axhline(
            float(value),
            color=REFERENCE_COLOR,
            lw=1.3,
            ls=style,
            label=f"{name} ({value:.1f})",
            gid=f"level:{name}",
        )
    for i, episode in enumerate(swaps):
        ax.axvline(
            float(episode),
            color="0.45",
            lw=0.9,
            ls=":",
            label=f"pool swap ({len(swaps)})" if i == 0 else None,
            gid=f"swap:{i}",
        )
    ax.set_xlabel("training episode")
    ax.set_ylabel("cumulative evaluation reward")
    ax.set_title(f"Learning curve: {agent_label}", y=TITLE_Y)
    ax.grid(alpha=0.3)
    smoothing = f", {smooth}-episode moving average" if smooth > 1 else ""
    title = f"mean over seeds, {confidence:.0%} CI" if max(seeds) > 1 else "one run"
    ax.legend(fontsize="small", title=title + smoothing, title_fontsize="small")
    return fig
