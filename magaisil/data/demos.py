"""The demonstration store the discriminators sample from, and its file format.

One torchrl ``ReplayBuffer`` over a ``LazyTensorStorage`` per agent group holds flat transitions
(``observation``, ``action``, ``eval_reward``, ``episode``, ``step``). The store starts as the recorded expert
demonstrations and, in MAGAISIL, is replaced wholesale by the self-imitation pool (:meth:`DemoStore.replace`).

``eval_reward`` and the per-trajectory returns are kept only for the simulated trainer (which compares an
agent's evaluation return with the demonstrations') and for metrics; learning never reads them.

The file format (header, checksum, version and metadata checks) is :mod:`magaisil.data.demofile`'s.
"""

from __future__ import annotations

import copy
import datetime as _dt
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyTensorStorage, ReplayBuffer

from magaisil.data.demofile import (
    FORMAT_VERSION,
    METADATA_KEYS,
    DemoStoreError,
    read_demo_file,
    write_demo_file,
)
from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.data.names import DEFAULT_DYNAMICS, DEFAULT_FOLLOWERS, dataset_name
from magaisil.envs.geometry import CONF_DIR

DATASET_DIR = CONF_DIR.parent / "datasets"  # the shipped demonstrations, rebuilt by `make demos`
AGENTS_PER_EPISODE = 100  # trajectory ids are episode * 100 + agent index
FIELDS = {
    "observation": torch.float32,
    "action": torch.int64,
    "eval_reward": torch.float32,
    "episode": torch.int64,
    "step": torch.int64,
}


def demo_paths(
    task_name: str,
    demos_name: str,
    path: str | Path | None = None,
    dynamics: str = DEFAULT_DYNAMICS,
    followers: int = DEFAULT_FOLLOWERS,
    root: Path = DATASET_DIR,
) -> tuple[Path, Path]:
    """The demonstration store file and its reference episodes (for plots) of a task and expert.

    Default: ``<root>/<name>.pt``, the name saying the dynamics and formation when they are not the
    default ones (:func:`magaisil.data.names.dataset_name`: ``task1_optimal_manoeuvring``,
    ``task1_suboptimal-2followers``); ``root``: the shipped ``datasets/``, or where a user's recordings go.
    """
    store = Path(path) if path else root / f"{dataset_name(task_name, demos_name, dynamics, followers)}.pt"
    return store, store.with_name(store.stem + "_episodes.npz")


def demo_dynamics(env_dynamics: str, demos_dynamics: str | None) -> str:
    """Whose demonstrations a run loads: its own dynamics', unless ``demos.dynamics`` names another one
    explicitly (a transfer study); :meth:`DemoStore.load` then checks the file against it."""
    return demos_dynamics or env_dynamics


def trajectory_id(episode: int, agent_index: int) -> int:
    """Unique id of one agent's trajectory: ``episode * 100 + agent_index`` (index in ``Episode.agents``)."""
    if not 0 <= agent_index < AGENTS_PER_EPISODE:
        raise ValueError(f"agent_index must lie in [0, {AGENTS_PER_EPISODE}), got {agent_index}")
    if episode < 0:
        raise ValueError(f"episode must be >= 0, got {episode}")
    return episode * AGENTS_PER_EPISODE + agent_index


def agent_trajectory_td(
    trajectory: AgentTrajectory, traj_id: int, device: str | torch.device = "cpu"
) -> TensorDict:
    """One agent's trajectory as the flat TensorDict the store and the self-imitation pool hold."""
    t = trajectory.length
    obs = np.asarray(trajectory.observations)
    if obs.ndim != 2 or obs.shape[0] != t:
        raise ValueError(
            f"trajectory {trajectory.agent}: observations must be (T={t}, obs_dim), got {obs.shape}"
        )
    rewards = np.asarray(trajectory.eval_rewards)
    if rewards.shape != (t,):
        raise ValueError(f"trajectory {trajectory.agent}: eval_rewards must be (T={t},), got {rewards.shape}")
    return TensorDict(
        {
            "observation": torch.as_tensor(obs, dtype=torch.float32),
            "action": torch.as_tensor(np.asarray(trajectory.actions), dtype=torch.int64),
            "eval_reward": torch.as_tensor(rewards, dtype=torch.float32),
            "episode": torch.full((t,), traj_id, dtype=torch.int64),
            "step": torch.arange(t, dtype=torch.int64),
        },
        batch_size=[t],
    ).to(device)


def _new_buffer(td: TensorDictBase, device: str | torch.device) -> ReplayBuffer:
    buffer = ReplayBuffer(storage=LazyTensorStorage(td.shape[0], device=device))
    buffer.extend(td)
    return buffer


class DemoStore:
    """Per-group demonstration transitions plus the evaluation return of each stored agent-trajectory.

    Build it with :meth:`from_episodes` or :meth:`load`; the constructor takes validated contents.
    """

    def __init__(
        self,
        contents: Mapping[str, TensorDictBase],
        episode_returns: Mapping[str, Mapping[int, float]],
        metadata: Mapping[str, Any],
        device: str | torch.device = "cpu",
    ) -> None:
        self.device = torch.device(device)
        self.metadata: dict[str, Any] = copy.deepcopy(dict(metadata))
        missing = [k for k in METADATA_KEYS if k not in self.metadata]
        if missing:
            raise DemoStoreError(f"DemoStore metadata lacks {missing}; required keys: {list(METADATA_KEYS)}")
        self._buffers: dict[str, ReplayBuffer] = {}
        self._pairs: dict[str, tuple[torch.Tensor, torch.Tensor]] = {}
        self._returns: dict[str, dict[int, float]] = {}
        self._cache: dict[str, tuple[float, list[np.ndarray]]] = {}
        obs_dims = self.metadata["obs_dims"]
        if sorted(contents) != sorted(obs_dims):
            raise DemoStoreError(
                f"DemoStore groups {sorted(contents)} differ from obs_dims groups {sorted(obs_dims)}"
            )
        for group in obs_dims:
            self._set(group, contents[group], episode_returns.get(group, {}))

    # ----------------------------------------------------------------------------------------- building
    @classmethod
    def from_episodes(
        cls,
        episodes: list[Episode],
        *,
        task: str,
        expert: str,
        obs_dims: Mapping[str, int],
        n_actions: int = 5,
        device: str | torch.device = "cpu",
    ) -> DemoStore:
        """Concatenate, per group, every agent-trajectory of ``episodes`` (ids: :func:`trajectory_id`)."""
        if not episodes:
            raise ValueError("DemoStore.from_episodes: episodes is empty")
        parts: dict[str, list[TensorDict]] = {g: [] for g in obs_dims}
        returns: dict[str, dict[int, float]] = {g: {} for g in obs_dims}
        seen: set[int] = set()
        for ep in episodes:
            if ep.task != task:
                raise ValueError(
                    f"DemoStore.from_episodes: episode {ep.episode} is of task {ep.task!r}, not {task!r}"
                )
            for index, traj in enumerate(ep.agents.values()):
                if traj.group not in parts:
                    raise ValueError(
                        f"DemoStore.from_episodes: agent {traj.agent} has group {traj.group!r}; "
                        f"allowed groups (obs_dims): {sorted(parts)}"
                    )
                tid = trajectory_id(ep.episode, index)
                if tid in seen:
                    raise ValueError(f"DemoStore.from_episodes: episode number {ep.episode} appears twice")
                seen.add(tid)
                parts[traj.group].append(agent_trajectory_td(traj, tid))
                returns[traj.group][tid] = traj.eval_return
        empty = [g for g, p in parts.items() if not p]
        if empty:
            raise ValueError(f"DemoStore.from_episodes: no trajectory of group(s) {empty}")
        metadata = {
            "task": task,
            "expert": expert,
            "obs_dims": {g: int(d) for g, d in obs_dims.items()},
            "n_actions": int(n_actions),
            "format_version": FORMAT_VERSION,
            "num_episodes": len(episodes),
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        }
        contents = {g: torch.cat(p, dim=0) for g, p in parts.items()}
        return cls(contents, returns, metadata, device=device)

    def validate(self, group: str, td: TensorDictBase, returns: Mapping[int, float]) -> TensorDictBase:
        """Raise :class:`DemoStoreError` unless ``td`` could be this group's contents (keys, dtypes, dims)."""
        where = f"DemoStore group {group!r}"
        keys = set(td.keys())
        if keys != set(FIELDS):
            raise DemoStoreError(f"{where}: keys must be {sorted(FIELDS)}, got {sorted(keys)}")
        if td.batch_dims != 1 or td.shape[0] == 0:
            raise DemoStoreError(
                f"{where}: contents must be a non-empty flat batch [N], got {list(td.shape)}"
            )
        for key, dtype in FIELDS.items():
            if td.get(key).dtype != dtype:
                raise DemoStoreError(f"{where}: {key} must be {dtype}, got {td.get(key).dtype}")
        obs_dim = self.metadata["obs_dims"][group]
        if td.get("observation").shape[1:] != (obs_dim,):
            raise DemoStoreError(
                f"{where}: observation must be (N, {obs_dim}), got {tuple(td.get('observation').shape)}"
            )
        action, n_actions = td.get("action"), self.metadata["n_actions"]
        low, high = int(action.min()), int(action.max())
        if low < 0 or high >= n_actions:
            raise DemoStoreError(f"{where}: action values must lie in [0, {n_actions}), got [{low}, {high}]")
        missing = sorted(set(td.get("episode").unique().tolist()) - set(returns))
        if missing:
            raise DemoStoreError(f"{where}: episode_returns lacks the trajectory ids {missing}")
        return td

    def _set(self, group: str, td: TensorDictBase, returns: Mapping[int, float]) -> None:
        td = self.validate(group, td, returns).to(self.device)
        present = set(td.get("episode").unique().tolist())
        self._buffers[group] = _new_buffer(td, self.device)
        view = self.data(group)  # views of the buffer's storage: what sample_pairs indexes
        self._pairs[group] = (view.get("observation"), view.get("action"))
        self._returns[group] = {int(k): float(v) for k, v in returns.items() if int(k) in present}
        self._cache.pop(group, None)

    # ----------------------------------------------------------------------------------------- reading
    @property
    def groups(self) -> list[str]:
        return list(self._buffers)

    def _buffer(self, group: str) -> ReplayBuffer:
        if group not in self._buffers:
            raise KeyError(f"DemoStore: unknown group {group!r}; groups: {self.groups}")
        return self._buffers[group]

    def size(self, group: str) -> int:
        return len(self._buffer(group))

    def data(self, group: str) -> TensorDictBase:
        """All transitions of ``group`` (a view of the storage: clone before modifying)."""
        buffer = self._buffer(group)
        return buffer[: len(buffer)]

    def sample(self, group: str, n: int, generator: torch.Generator | None = None) -> TensorDictBase:
        """``n`` transitions (``observation``, ``action``), uniform with replacement.

        Indices are drawn on the CPU from ``generator`` so that a seeded generator gives the same batch on
        any device.
        """
        obs, act = self.sample_pairs(group, n, generator)
        return TensorDict({"observation": obs, "action": act}, batch_size=[n])

    def sample_pairs(
        self, group: str, n: int, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`sample` as plain tensors (observations, actions): the same draws, without the
        replay buffer's indexing of every field (~20 us against its ~100 us; the discriminator and
        behaviour cloning sample each seed's store at every step)."""
        if n < 1:
            raise ValueError(f"DemoStore.sample: n must be >= 1, got {n}")
        if group not in self._pairs:
            self._buffer(group)  # the KeyError that names the groups
        obs, act = self._pairs[group]
        index = torch.randint(obs.shape[0], (n,), generator=generator)
        return obs[index], act[index]

    def episode_returns(self, group: str) -> dict[int, float]:
        """Evaluation return of each stored agent-trajectory, by trajectory id."""
        self._buffer(group)
        return dict(self._returns[group])

    def _summary(self, group: str) -> tuple[float, list[np.ndarray]]:
        if group not in self._cache:
            td = self.data(group)
            episode, step = td.get("episode").cpu(), td.get("step").cpu()
            rewards = td.get("eval_reward").cpu()
            arrays = []
            for tid in episode.unique().tolist():  # unique() sorts
                rows = (episode == tid).nonzero().squeeze(-1)
                rows = rows[step[rows].argsort()]
                arrays.append(rewards[rows].numpy().copy())
            mean = float(np.mean(list(self._returns[group].values())))
            self._cache[group] = (mean, arrays)
        return self._cache[group]

    def mean_episode_return(self, group: str) -> float:
        """Mean evaluation return of the agent-trajectories present in ``group``."""
        self._buffer(group)
        return self._summary(group)[0]

    def episode_reward_arrays(self, group: str) -> list[np.ndarray]:
        """Per-step evaluation rewards of each stored agent-trajectory (stored steps only), in id order."""
        self._buffer(group)
        return [a.copy() for a in self._summary(group)[1]]

    # ----------------------------------------------------------------------------------------- writing
    def replace(self, group: str, td: TensorDictBase, episode_returns: Mapping[int, float]) -> None:
        """Swap the contents of ``group`` wholesale; ``episode_returns`` must cover every id in ``td``."""
        self._buffer(group)
        self._set(group, td, episode_returns)

    def _payload(self) -> dict[str, Any]:
        return {
            "metadata": copy.deepcopy(self.metadata),
            "groups": {
                g: {k: v.detach().cpu().clone() for k, v in self.data(g).items()} for g in self.groups
            },
            "episode_returns": {g: dict(r) for g, r in self._returns.items()},
        }

    def state_dict(self) -> dict[str, Any]:
        """Contents, per-trajectory returns and metadata, as plain CPU tensors and Python values."""
        return self._payload()

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore contents from a checkpoint; task, obs_dims and n_actions must match this store's."""
        try:
            metadata, groups, returns = state["metadata"], state["groups"], state["episode_returns"]
        except KeyError as err:
            raise DemoStoreError(
                f"DemoStore state lacks {err}; required keys: metadata, groups, episode_returns"
            ) from err
        for key in ("task", "obs_dims", "n_actions"):
            if metadata.get(key) != self.metadata[key]:
                raise DemoStoreError(
                    f"DemoStore state: {key} is {metadata.get(key)!r}, expected {self.metadata[key]!r}"
                )
        restored = DemoStore(_contents(groups), returns, metadata, device=self.device)
        self.metadata = restored.metadata
        self._buffers, self._returns, self._cache = restored._buffers, restored._returns, {}
        self._pairs = restored._pairs

    # ----------------------------------------------------------------------------------------- files
    def save(self, path: str | Path) -> Path:
        """Write the store atomically (:func:`magaisil.data.demofile.write_demo_file`)."""
        return write_demo_file(path, self._payload())

    @classmethod
    def load(
        cls,
        path: str | Path,
        *,
        expect: Mapping[str, Any] | None = None,
        device: str | torch.device = "cpu",
    ) -> DemoStore:
        """Read a file written by :meth:`save`; ``expect`` lists metadata values the caller relies on."""
        state = read_demo_file(path, expect)
        try:
            return cls(_contents(state["groups"]), state["episode_returns"], state["metadata"], device=device)
        except (KeyError, DemoStoreError) as err:
            raise DemoStoreError(f"demonstration file {Path(path)}: invalid contents ({err})") from err


def _contents(groups: Mapping[str, Mapping[str, torch.Tensor]]) -> dict[str, TensorDict]:
    out = {}
    for group, fields in groups.items():
        if not fields:
            raise DemoStoreError(f"group {group!r}: no fields; required: {sorted(FIELDS)}")
        lengths = {k: v.shape[0] for k, v in fields.items()}
        if len(set(lengths.values())) != 1:
            raise DemoStoreError(f"group {group!r}: fields have different lengths {lengths}")
        out[group] = TensorDict(dict(fields), batch_size=[next(iter(lengths.values()))])
    return out
