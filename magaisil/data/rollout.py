"""Cut batched TorchRL rollouts ([B, T] TensorDicts from ``env.rollout`` or a collector) into episodes.

Episodes span collector batches, so :class:`EpisodeTracker` keeps each environment's unfinished part
and emits an :class:`~magaisil.data.episode.Episode` when its ``done`` flag arrives. The learner (to show
trajectories to the trainer) and the demonstration recorder both go through it.
"""

from __future__ import annotations

import numpy as np
from tensordict import TensorDictBase

from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.envs.core import END_REASONS

_STEP_KEYS = ("observation", "action", "position", "heading")


class EpisodeTracker:
    """Accumulates per-environment steps across batches and returns the episodes that finished."""

    def __init__(self, task: str, group_map: dict[str, list[str]], num_envs: int, sectors: int = 6) -> None:
        self.task, self.group_map, self.num_envs, self.sectors = task, group_map, num_envs, sectors
        self._parts: list[list[dict[str, dict[str, np.ndarray]]]] = [[] for _ in range(num_envs)]
        self.finished = 0
        # the frame in its batch at which each episode the last batch finished ended, in the order returned:
        # env b's step t of a [B, T] batch is frame t B + b + 1 (the collector steps the B envs together)
        self.end_frames: list[int] = []

    def reset(self) -> None:
        """Forget unfinished episodes (e.g. after the environments were reset for a resume)."""
        self._parts = [[] for _ in range(self.num_envs)]

    def _arrays(self, td: TensorDictBase) -> dict[str, dict[str, np.ndarray]]:
        out = {}
        for group in self.group_map:
            g = {k: td.get((group, k)).cpu().numpy() for k in _STEP_KEYS}
            g["eval_reward"] = td.get(("next", group, "eval_reward")).cpu().numpy()[..., 0]
            g["next_position"] = td.get(("next", group, "position")).cpu().numpy()
            g["next_heading"] = td.get(("next", group, "heading")).cpu().numpy()
            out[group] = g
        return out

    def process(self, td: TensorDictBase) -> list[Episode]:
        """Consume a [B, T] batch; return the episodes that ended in it, in order of ending."""
        arrays = self._arrays(td)
        done = td.get(("next", "done")).cpu().numpy().reshape(self.num_envs, -1)
        reason = td.get(("next", "end_reason")).cpu().numpy().reshape(self.num_envs, -1)
        success = td.get(("next", "success")).cpu().numpy().reshape(self.num_envs, -1)
        ended: list[tuple[int, int, Episode]] = []
        for b in range(self.num_envs):
            start = 0
            for t in np.flatnonzero(done[b]):
                self._parts[b].append(self._slice(arrays, b, start, t + 1))
                ended.append(
                    (int(t), b, self._finish(self._parts[b], END_REASONS[reason[b, t]], bool(success[b, t])))
                )
                self._parts[b] = []
                start = t + 1
            if start < done.shape[1]:
                self._parts[b].append(self._slice(arrays, b, start, done.shape[1]))
        ended.sort(key=lambda e: (e[0], e[1]))
        self.end_frames = [t * self.num_envs + b + 1 for t, b, _ in ended]
        for _, _, ep in ended:
            ep.episode = self.finished
            self.finished += 1
        return [ep for _, _, ep in ended]

    def end_frame(self, ep: Episode) -> int:
        """The frame in the last batch at which ``ep`` (one of the episodes it returned) ended."""
        return self.end_frames[ep.episode - self.finished + len(self.end_frames)]

    @staticmethod
    def _slice(arrays: dict[str, dict[str, np.ndarray]], b: int, start: int, stop: int) -> dict:
        return {g: {k: v[b, start:stop] for k, v in a.items()} for g, a in arrays.items()}

    def _finish(self, parts: list[dict], end_reason: str, success: bool) -> Episode:
        agents: dict[str, AgentTrajectory] = {}
        for group, names in self.group_map.items():
            cat = {k: np.concatenate([p[group][k] for p in parts]) for k in parts[0][group]}
            for i, name in enumerate(names):
                obs = cat["observation"][:, i].astype(np.float32)
                follower = group != "leader"
                agents[name] = AgentTrajectory(
                    agent=name,
                    group=group,
                    observations=obs,
                    actions=cat["action"][:, i].astype(np.int64),
                    eval_rewards=cat["eval_reward"][:, i].astype(np.float32),
                    positions=np.concatenate([cat["position"][:, i], cat["next_position"][-1:, i]]).astype(
                        np.float32
                    ),
                    headings=np.concatenate([cat["heading"][:, i], cat["next_heading"][-1:, i]]).astype(
                        np.float32
                    ),
                    wall_distance=obs[:, -self.sectors :].min(axis=1),
                    leader_distance=obs[:, 0].copy() if follower else None,
                    heading_deviation=obs[:, 1].copy() if follower else None,
                )
        return Episode(episode=-1, task=self.task, end_reason=end_reason, success=success, agents=agents)
