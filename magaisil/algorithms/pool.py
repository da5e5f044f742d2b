"""The trainer's self-imitation pool as a part an algorithm can have (MAGAISIL, filtered BC).

After each episode the judge's accepted trajectories arrive through :meth:`accept` (from the offer desk,
:mod:`magaisil.judges.desk`); they fill a pool that, once full, replaces the group's demonstration store
(paper Fig. 1). Mixed in before the algorithm it extends: ``class MAGAISIL(JudgedPool, MAGAIL)``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import torch

from magaisil.data.demos import agent_trajectory_td, trajectory_id
from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.judges.base import Offer
from magaisil.selfimitation import SelfImitationPool

# Trajectory ids of the learner's own episodes start here, so they never collide with demonstration ids.
OWN_EPISODE_OFFSET = 1_000_000


class JudgedPool:
    """Pool, swap and the current demonstration reference; the rest comes from the algorithm it extends."""

    uses_judge: ClassVar[bool] = True

    def __init__(self, cfg: Any, env, store, device: torch.device) -> None:
        super().__init__(cfg, env, store, device)
        self.pool = SelfImitationPool(store, capacity=self.algo.pool_capacity, enabled=self.algo.pool)
        self.swaps: list = []
        self.swapped = False
        # Per group, the best-return trajectory of the current demonstrations (once a swap made them ours)
        # and of the pool being filled: what the trainer's plots are drawn against.
        self.demo_reference: dict[str, AgentTrajectory] = {}
        self._pool_best: dict[str, AgentTrajectory] = {}

    def accept(self, offer: Offer, agent_index: int) -> dict[str, float]:
        """Add one accepted trajectory to its group's pool; a full pool swaps into the store."""
        metrics: dict[str, float] = {}
        traj, g = offer.trajectory, offer.group
        if g not in self._pool_best or traj.eval_return > self._pool_best[g].eval_return:
            self._pool_best[g] = traj
        td = agent_trajectory_td(traj, trajectory_id(OWN_EPISODE_OFFSET + offer.episode, agent_index))
        for swap in self.pool.add(g, td, traj.eval_return, episode=offer.episode):
            self.demo_reference[g] = self._pool_best.pop(g, traj)
            self.swaps.append(swap)
            self.swapped = True
            metrics[f"pool/swap_new_return_{swap.group}"] = swap.new_mean_return
            metrics[f"pool/swap_old_return_{swap.group}"] = swap.old_mean_return
        if self.pool.fill(g) and g not in self._pool_best:  # the rest of it opened the next pool
            self._pool_best[g] = traj
        return metrics

    def reference_episode(self, initial: Episode | None) -> Episode | None:
        """The demonstration the trainer's plots compare against: per agent, the best-return trajectory of
        its group's current demonstrations once a swap has replaced them, else ``initial``'s (the shipped
        demonstration episode). Agents of one group share their group's trajectory."""
        if initial is None or not self.demo_reference:
            return initial
        agents = {
            name: dataclasses.replace(self.demo_reference[t.group], agent=name)
            if t.group in self.demo_reference
            else t
            for name, t in initial.agents.items()
        }
        return Episode(initial.episode, initial.task, initial.end_reason, initial.success, agents)

    def on_episodes(self, episodes: list[Episode]) -> dict[str, float]:
        """After the batch's accepted trajectories arrived: behaviour cloning after a swap, pool metrics."""
        metrics: dict[str, float] = super().on_episodes(episodes)
        if self.swapped and self.algo.bc_on_swap_steps:
            metrics |= self.behaviour_cloning(self.algo.bc_on_swap_steps, prefix="bc_on_swap")
        self.swapped = False
        metrics |= {f"pool/fill_{g}": float(self.pool.fill(g)) for g in self.groups}
        metrics |= {f"demos/mean_return_{g}": self.store.mean_episode_return(g) for g in self.groups}
        metrics["pool/swaps"] = float(len(self.swaps))
        return metrics

    def state_dict(self) -> dict[str, Any]:
        return super().state_dict() | {
            "pool": self.pool.state_dict(),
            "swaps": [vars(s) for s in self.swaps],
            "demo_reference": dict(self.demo_reference),
            "pool_best": dict(self._pool_best),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        from magaisil.selfimitation import SwapEvent

        super().load_state_dict(state)
        self.pool.load_state_dict(state["pool"])
        self.swaps = [SwapEvent(**s) for s in state["swaps"]]
        self.demo_reference = dict(state["demo_reference"])
        self._pool_best = dict(state["pool_best"])
