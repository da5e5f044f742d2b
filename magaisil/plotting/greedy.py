"""The figure of :mod:`magaisil.greedy`: where a policy's argmax and its sampled version part.

Four panels over the greedy trajectory's steps: the follower's heading deviation a_F (greedy, and the fully
sampled episodes faint behind it, with the +-60 deg termination limit), the follower's and the leader's
action probabilities (stacked, the argmax's rudder angle against the sampled policy's mean rudder angle),
and the success of the policy sampled from each step of the greedy trajectory on. A vertical line marks
the step from which no sampled continuation succeeds.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from magaisil.plotting.common import PALETTE, TITLE_Y, new_figure

if TYPE_CHECKING:
    from magaisil.greedy import GreedyTrace

LIMIT_DEG = 60.0  # the paper's rule 3: |a_F| >= pi/3 ends the episode


def plot_greedy_trace(trace: GreedyTrace) -> Figure:
    """The four panels, one shared step axis."""
    fig = new_figure((10.0, 10.0))
    axes = fig.subplots(4, 1, sharex=True)
    t = np.arange(trace.steps)
    lost = trace.unrecoverable_step()
    ax = axes[0]
    for row in trace.sampled_heading_deg:
        ax.plot(np.arange(len(row)), row, color="0.75", lw=0.6)
    ax.plot(t, trace.heading_deviation_deg, color=PALETTE[0], lw=1.8, label=f"greedy ({trace.greedy_end})")
    ax.plot([], [], color="0.75", label=f"sampled from the start ({trace.sampled_success:.0%} succeed)")
    for sign in (-1, 1):
        ax.axhline(sign * LIMIT_DEG, color="k", ls=":", lw=0.8)
    ax.set_ylabel("a_F (deg)")
    ax.set_ylim(-75, 75)
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(f"{trace.task}: the greedy trajectory and the sampled policy", y=TITLE_Y)
    rudder = np.asarray(trace.rudder_deg)
    for ax, group in zip(axes[1:3], ("follower", "leader"), strict=True):
        p = trace.probs[group]
        ax.stackplot(t, p.T, labels=trace.action_names, colors=PALETTE[: p.shape[1]], alpha=0.75)
        ax.set_ylim(0, 1)
        ax.set_ylabel(f"{group} P(action)")
        twin = ax.twinx()
        twin.plot(t, rudder[p.argmax(-1)], color="k", lw=1.2, label="argmax rudder")
        twin.plot(t, p @ rudder, color="k", ls="--", lw=1.0, label="sampled mean rudder")
        twin.set_ylim(-1.1 * np.abs(rudder).max(), 1.1 * np.abs(rudder).max())
        twin.set_ylabel("upper rudder (deg)")
        if group == "follower":
            ax.legend(loc="upper left", fontsize=7, ncol=len(trace.action_names))
            twin.legend(loc="lower left", fontsize=7)
    ax = axes[3]
    ax.plot(trace.branch_steps, trace.branch_success, "o-", color=PALETTE[2], ms=3)
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel("success sampled\nfrom this step on")
    ax.set_xlabel("step of the greedy trajectory")
    if lost is not None:
        for a in axes:
            a.axvline(lost, color="k", lw=1.0, ls="-.")
        ax.annotate(f"unrecoverable from step {lost}", (lost, 0.5), xytext=(4, 0), textcoords="offset points")
    return fig
