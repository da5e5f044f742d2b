"""The temporary trajectory pool of MAGAISIL (paper Sec. Methodology).

Trajectories the trainer accepted are appended to the pool of their agent group; when a pool holds
``capacity`` state-action pairs (paper: 2000) its contents replace that group's demonstrations and it is
emptied. With ``enabled=False`` the pool ignores everything, which turns MAGAISIL into MAGAIL.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase

from magaisil.data.demos import FIELDS, DemoStore


@dataclass
class SwapEvent:
    """One replacement of a group's demonstrations; returns are the store's mean evaluation returns."""

    group: str
    episode: int  # training episode whose accepted trajectory filled the pool
    size: int  # state-action pairs swapped in (always the pool capacity)
    old_mean_return: float
    new_mean_return: float


class SelfImitationPool:
    """One pool per agent group of ``store``, swapping into it every ``capacity`` accepted pairs.

    Every swap carries exactly ``capacity`` pairs: when a trajectory overflows the pool, the pairs that fit
    complete it (and trigger the swap) and the rest start the next pool. A trajectory split this way counts,
    with its full evaluation return, in the mean return of both swaps it contributes to.
    """

    def __init__(self, store: DemoStore, capacity: int = 2000, enabled: bool = True) -> None:
        if not isinstance(capacity, int) or capacity < 1:
            raise ValueError(f"SelfImitationPool: capacity must be a positive int, got {capacity!r}")
        self.store = store
        self.capacity = capacity
        self.enabled = bool(enabled)
        self.swaps: list[SwapEvent] = []
        self._parts: dict[str, list[TensorDictBase]] = {g: [] for g in store.groups}
        self._fill: dict[str, int] = {g: 0 for g in store.groups}
        self._returns: dict[str, dict[int, float]] = {g: {} for g in store.groups}

    def _check_group(self, group: str) -> None:
        if group not in self._parts:
            raise KeyError(f"SelfImitationPool: unknown group {group!r}; groups: {list(self._parts)}")

    def fill(self, group: str) -> int:
        """State-action pairs waiting in the pool of ``group``."""
        self._check_group(group)
        return self._fill[group]

    def add(
        self, group: str, trajectory: TensorDictBase, episode_return: float, episode: int
    ) -> list[SwapEvent]:
        """Append one accepted agent-trajectory; returns the swaps it caused (usually none, at most a few).

        ``trajectory`` is a flat TensorDict with the store's keys (see ``demos.agent_trajectory_td``) whose
        ``episode`` column is the trajectory id; ``episode_return`` is its full evaluation return and
        ``episode`` the training episode, recorded in the swap events.
        """
        self._check_group(group)
        if not self.enabled:
            return []
        if set(trajectory.keys()) != set(FIELDS) or trajectory.batch_dims != 1:
            raise ValueError(
                f"SelfImitationPool.add: trajectory must be a flat [T] TensorDict with keys "
                f"{sorted(FIELDS)}, got keys {sorted(trajectory.keys())} and shape {list(trajectory.shape)}"
            )
        ids = trajectory.get("episode").unique()
        if ids.numel() != 1:
            raise ValueError(f"SelfImitationPool.add: one trajectory id expected, got {ids.tolist()}")
        traj_id = int(ids.item())
        self.store.validate(group, trajectory, {traj_id: episode_return})
        events = []
        rest = trajectory.to(self.store.device).clone()  # the caller may reuse its tensors
        while rest.shape[0] > 0:
            take = min(self.capacity - self._fill[group], rest.shape[0])
            self._parts[group].append(rest[:take])
            self._fill[group] += take
            self._returns[group][traj_id] = float(episode_return)
            rest = rest[take:]
            if self._fill[group] == self.capacity:
                events.append(self._swap(group, episode))
        return events

    def _swap(self, group: str, episode: int) -> SwapEvent:
        old = self.store.mean_episode_return(group)
        self.store.replace(group, torch.cat(self._parts[group], dim=0), self._returns[group])
        event = SwapEvent(group, episode, self.capacity, old, self.store.mean_episode_return(group))
        self.swaps.append(event)
        self._parts[group], self._fill[group], self._returns[group] = [], 0, {}
        return event

    def state_dict(self) -> dict[str, Any]:
        """Pool contents (CPU tensors), their returns and the swap history."""
        pools = {}
        for group, parts in self._parts.items():
            data = torch.cat(parts, dim=0).cpu().to_dict() if parts else None
            pools[group] = {"data": data, "returns": dict(self._returns[group])}
        return {
            "capacity": self.capacity,
            "enabled": self.enabled,
            "pools": pools,
            "swaps": [asdict(e) for e in self.swaps],
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore a checkpoint taken with the same capacity, enabled flag and groups."""
        for key in ("capacity", "enabled"):
            if state[key] != getattr(self, key):
                raise ValueError(
                    f"SelfImitationPool state: {key} is {state[key]!r}, "
                    f"but this pool has {getattr(self, key)!r}"
                )
        if sorted(state["pools"]) != sorted(self._parts):
            raise ValueError(
                f"SelfImitationPool state: groups {sorted(state['pools'])} differ from {sorted(self._parts)}"
            )
        for group, pool in state["pools"].items():
            data = pool["data"]
            if data is None:
                self._parts[group], self._fill[group] = [], 0
            else:
                td = TensorDict(data, batch_size=[len(data["step"])]).to(self.store.device)
                self._parts[group], self._fill[group] = [td], td.shape[0]
            self._returns[group] = {int(k): float(v) for k, v in pool["returns"].items()}
        self.swaps = [SwapEvent(**e) for e in state["swaps"]]
