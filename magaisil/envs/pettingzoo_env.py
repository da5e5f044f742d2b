"""The PettingZoo face: a ``ParallelEnv`` over one formation of the shared :class:`FormationCore`.

Agents are ``leader_0``, ``follower_0``, ... ; rewards are the paper's evaluation rewards (the only
rewards the world defines); ``infos`` carry ``end_reason`` and ``success`` once an episode ends.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from pettingzoo import ParallelEnv

from magaisil.envs.config import EnvConfig
from magaisil.envs.core import END_REASONS, FormationCore
from magaisil.envs.geometry import Task


class FormationParallelEnv(ParallelEnv):
    metadata = {"render_modes": ["rgb_array"], "name": "magaisil_formation_v0", "is_parallelizable": True}

    def __init__(self, task: Task, cfg: EnvConfig, render_mode: str | None = None,
                 device: torch.device | str = "cpu") -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be one of [None, 'rgb_array'], got {render_mode!r}")
        self.task, self.cfg, self.render_mode = task, cfg, render_mode
        self.core = FormationCore(task, cfg, 1, device)
        self.possible_agents = ["leader_0"] + [f"follower_{i}" for i in range(cfg.num_followers)]
        self.agents: list[str] = []
        r = cfg.sonar.max_range
        sonar_low, sonar_high = np.zeros(cfg.sonar.sectors), np.full(cfg.sonar.sectors, r)
        self._obs_spaces = {"leader_0": spaces.Box(sonar_low, sonar_high, dtype=np.float32)}
        follower_low = np.concatenate([[0.0, -np.pi], sonar_low]).astype(np.float32)
        follower_high = np.concatenate([[np.inf, np.pi], sonar_high]).astype(np.float32)
        for name in self.possible_agents[1:]:
            self._obs_spaces[name] = spaces.Box(follower_low, follower_high, dtype=np.float32)
        self._n_actions = self.core.dynamics.n_actions

    @functools.lru_cache(maxsize=None)  # noqa: B019 - PettingZoo's documented pattern; one env per instance
    def observation_space(self, agent: str) -> spaces.Space:
        return self._obs_spaces[agent]

    @functools.lru_cache(maxsize=None)  # noqa: B019
    def action_space(self, agent: str) -> spaces.Space:
        return spaces.Discrete(self._n_actions)

    def _observations(self) -> dict[str, np.ndarray]:
        leader = self.core.leader_obs[0, 0].cpu().numpy()
        followers = self.core.follower_obs[0].cpu().numpy()
        obs = {"leader_0": leader}
        obs.update({name: followers[i] for i, name in enumerate(self.possible_agents[1:])})
        return obs

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self.core.seed(seed)
        self.core.reset()
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, int]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        missing = set(self.agents) - set(actions)
        if missing:
            raise ValueError(f"actions missing for agents {sorted(missing)}")
        act = torch.tensor([[int(actions[a]) for a in self.possible_agents]], device=self.core.device)
        out = self.core.step(act)
        obs = self._observations()
        reward = out.eval_reward[0].cpu().numpy()
        terminated, truncated = bool(out.terminated[0]), bool(out.truncated[0])
        rewards = {a: float(reward[i]) for i, a in enumerate(self.possible_agents)}
        info: dict[str, Any] = {}
        if terminated or truncated:
            info = {"end_reason": END_REASONS[int(out.end_reason[0])], "success": bool(out.success[0])}
        agents = self.agents
        terms = {a: terminated for a in agents}
        truncs = {a: truncated for a in agents}
        infos = {a: dict(info) for a in agents}
        if terminated or truncated:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        from magaisil.plotting import render_frame

        return render_frame(self.task, self.core.position[0].cpu().numpy(), self.core.heading[0].cpu().numpy())

    def state(self) -> np.ndarray:
        """Global state: every AUV's (x, y, heading)."""
        c = self.core
        return torch.cat([c.position[0], c.heading[0, :, None]], dim=-1).flatten().cpu().numpy()

    def close(self) -> None:
        pass
