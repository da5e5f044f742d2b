"""GASIL's buffer as a pool (Guo et al. 2018): the K best own agent-trajectories by evaluation return.

Seeded with the demonstrations, it keeps per agent group the K best trajectories seen so far and replaces
the group's demonstration store whenever it changes. No judge: it ranks by the pre-defined return.
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase

from magaisil.algorithms.pool import OWN_EPISODE_OFFSET, NoPool
from magaisil.data.demos import DemoStore, agent_trajectory_td, trajectory_id
from magaisil.data.episode import Episode
from magaisil.judges.base import Offer

Entry = tuple[float, int, TensorDictBase]  # (return, trajectory id, transitions)


class TopKPool(NoPool):
    """One seed's top-K lists per group, best first, and how often they refreshed the store (no judge, no
    swaps, the shipped reference episode: :class:`NoPool`'s answers)."""

    def __init__(self, store: DemoStore, algo: Any, groups: list[str]) -> None:
        self.store, self.groups, self.k = store, groups, int(algo.top_k)
        self.top: dict[str, list[Entry]] = {}
        for g in groups:
            data, returns = store.data(g), store.episode_returns(g)
            ids = data.get("episode")
            entries = [(returns[i], i, data[ids == i].clone()) for i in ids.unique().tolist()]
            self.top[g] = sorted(entries, key=lambda e: -e[0])[: self.k]
        self.refreshes = 0

    def accept(self, offer: Offer, agent_index: int) -> dict[str, float]:
        raise NotImplementedError("a top-K pool ranks by return and takes no judged trajectories")

    def on_episodes(self, episodes: list[Episode]) -> bool:
        """Keep the K best trajectories per group; True when a group's store was replaced."""
        changed = set()
        for ep in episodes:
            for agent_index, traj in enumerate(ep.agents.values()):
                top = self.top[traj.group]
                if len(top) >= self.k and traj.eval_return <= top[-1][0]:
                    continue
                tid = trajectory_id(OWN_EPISODE_OFFSET + ep.episode, agent_index)
                top.append((traj.eval_return, tid, agent_trajectory_td(traj, tid)))
                top.sort(key=lambda e: -e[0])
                del top[self.k :]
                changed.add(traj.group)
        for g in changed:
            self.store.replace(g, torch.cat([e[2] for e in self.top[g]]), {e[1]: e[0] for e in self.top[g]})
            self.refreshes += 1
        return bool(changed)

    def metrics(self) -> dict[str, float]:
        metrics = {f"demos/mean_return_{g}": self.store.mean_episode_return(g) for g in self.groups}
        return metrics | {"gasil/refreshes": float(self.refreshes)}

    def state_dict(self) -> dict[str, Any]:
        return {
            "top": {g: [(r, i, td.to_dict()) for r, i, td in t] for g, t in self.top.items()},
            "refreshes": self.refreshes,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.top = {
            g: [(r, i, TensorDict(td, batch_size=[len(td["step"])])) for r, i, td in t]
            for g, t in state["top"].items()
        }
        self.refreshes = state["refreshes"]
