"""The pool: the part of an algorithm that replaces a seed's demonstrations with the seed's own trajectories.

An algorithm names its pool's class (``pool_class``) and each seed's
:class:`~magaisil.algorithms.seed.SeedSlot` holds one. :class:`Pool` is all the algorithm and the training
loop ask of it: they never look inside. Three pools exist:

- :class:`JudgedPool`, the trainer's (MAGAISIL, filtered BC): after each episode the judge's accepted
  trajectories arrive through :meth:`JudgedPool.accept` (from the offer desk, :mod:`magaisil.judges.desk`);
  they fill a pool that, once full, replaces the group's demonstration store (paper Fig. 1);
- GASIL's top-K buffer (:mod:`magaisil.algorithms.topk`), which ranks by return and needs no judge;
- :class:`NoPool` (MAGAIL, BC, IPPO): the demonstrations stay as shipped.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar, Protocol

from magaisil.data.demos import DemoStore, agent_trajectory_td, trajectory_id
from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.judges.base import Offer
from magaisil.selfimitation import SelfImitationPool, SwapEvent

# Trajectory ids of the learner's own episodes start here, so they never collide with demonstration ids.
OWN_EPISODE_OFFSET = 1_000_000


class Pool(Protocol):
    """What replaces a seed's demonstrations with its own trajectories, as the algorithm and loop see it."""

    uses_judge: ClassVar[bool]  # True: the judge's accepted trajectories reach accept()

    def accept(self, offer: Offer, agent_index: int) -> dict[str, float]:
        """One trajectory the judge accepted (only where :attr:`uses_judge`)."""
        ...

    def on_episodes(self, episodes: list[Episode]) -> bool:
        """The batch's finished episodes; True when the store changed since the last call."""
        ...

    def metrics(self) -> dict[str, float]:
        """What the pool logs after each batch (its own metric names)."""
        ...

    def status(self) -> dict[str, Any]:
        """Progress fields for the judge's page (capacity, fill, swaps); empty where there are none."""
        ...

    def postfix(self) -> dict[str, str]:
        """Its short fields on the progress bar."""
        ...

    def swap_episodes(self, group: str) -> list[int]:
        """The training episodes at which ``group``'s demonstrations were replaced (for the plots)."""
        ...

    def reference_episode(self, initial: Episode | None) -> Episode | None:
        """The demonstration episode the plots compare against now (``initial``: the shipped one)."""
        ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


class NoPool:
    """The demonstrations stay as shipped (MAGAIL, BC, IPPO)."""

    uses_judge: ClassVar[bool] = False

    def __init__(self, store: DemoStore, algo: Any, groups: list[str]) -> None:
        pass

    def accept(self, offer: Offer, agent_index: int) -> dict[str, float]:
        raise NotImplementedError("an algorithm without a judged pool takes no judged trajectories")

    def on_episodes(self, episodes: list[Episode]) -> bool:
        return False

    def metrics(self) -> dict[str, float]:
        return {}

    def status(self) -> dict[str, Any]:
        return {}

    def postfix(self) -> dict[str, str]:
        return {}

    def swap_episodes(self, group: str) -> list[int]:
        return []

    def reference_episode(self, initial: Episode | None) -> Episode | None:
        return initial

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        pass


class JudgedPool:
    """One seed's pool of judge-accepted trajectories, its swaps and its current demonstration reference."""

    uses_judge: ClassVar[bool] = True

    def __init__(self, store: DemoStore, algo: Any, groups: list[str]) -> None:
        self.store, self.groups = store, groups
        self.pool = SelfImitationPool(store, capacity=algo.pool_capacity, enabled=algo.pool)
        self.swapped = False  # a swap since the last on_episodes
        # Per group, the best-return trajectory of the current demonstrations (once a swap made them ours)
        # and of the pool being filled: what the trainer's plots are drawn against.
        self.demo_reference: dict[str, AgentTrajectory] = {}
        self.pool_best: dict[str, AgentTrajectory] = {}

    @property
    def capacity(self) -> int:
        return self.pool.capacity

    @property
    def swaps(self) -> list[SwapEvent]:
        return self.pool.swaps

    def fill(self, group: str) -> int:
        """State-action pairs in ``group``'s pool now (a swap empties it)."""
        return self.pool.fill(group)

    def accept(self, offer: Offer, agent_index: int) -> dict[str, float]:
        """Add one accepted trajectory to its group's pool; a full pool swaps into the store."""
        metrics: dict[str, float] = {}
        traj, g = offer.trajectory, offer.group
        best = self.pool_best
        if g not in best or traj.eval_return > best[g].eval_return:
            best[g] = traj
        td = agent_trajectory_td(traj, trajectory_id(OWN_EPISODE_OFFSET + offer.episode, agent_index))
        for swap in self.pool.add(g, td, traj.eval_return, episode=offer.episode):
            self.demo_reference[g] = best.pop(g, traj)
            self.swapped = True
            metrics[f"pool/swap_new_return_{swap.group}"] = swap.new_mean_return
            metrics[f"pool/swap_old_return_{swap.group}"] = swap.old_mean_return
        if self.pool.fill(g) and g not in best:  # the rest of it opened the next pool
            best[g] = traj
        return metrics

    def on_episodes(self, episodes: list[Episode]) -> bool:
        """The accepted trajectories arrived before (the desk's exchange); True after a swap."""
        swapped, self.swapped = self.swapped, False
        return swapped

    def metrics(self) -> dict[str, float]:
        metrics = {f"pool/fill_{g}": float(self.pool.fill(g)) for g in self.groups}
        metrics |= {f"demos/mean_return_{g}": self.store.mean_episode_return(g) for g in self.groups}
        metrics["pool/swaps"] = float(len(self.pool.swaps))
        return metrics

    def status(self) -> dict[str, Any]:
        return {
            "pool_capacity": self.pool.capacity,
            "pool_fill": {g: float(self.pool.fill(g)) for g in self.groups},
            "swaps": float(len(self.pool.swaps)),
        }

    def postfix(self) -> dict[str, str]:
        return {"pool": "/".join(str(self.pool.fill(g)) for g in self.groups), "swaps": str(len(self.swaps))}

    def swap_episodes(self, group: str) -> list[int]:
        return [e.episode for e in self.pool.swaps if e.group == group]

    def reference_episode(self, initial: Episode | None) -> Episode | None:
        """Per agent, the best-return trajectory of its group's current demonstrations once a swap has
        replaced them, else ``initial``'s (the shipped demonstration episode). Agents of one group share
        their group's trajectory."""
        reference = self.demo_reference
        if initial is None or not reference:
            return initial
        agents = {
            name: dataclasses.replace(reference[t.group], agent=name) if t.group in reference else t
            for name, t in initial.agents.items()
        }
        return Episode(initial.episode, initial.task, initial.end_reason, initial.success, agents)

    def state_dict(self) -> dict[str, Any]:
        return {
            "pool": self.pool.state_dict(),
            "swaps": [vars(s) for s in self.pool.swaps],  # also in "pool"; kept for readers of checkpoints
            "demo_reference": dict(self.demo_reference),
            "pool_best": dict(self.pool_best),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.pool.load_state_dict(state["pool"])  # its swaps too ("swaps" repeats them)
        self.demo_reference = dict(state["demo_reference"])
        self.pool_best = dict(state["pool_best"])
