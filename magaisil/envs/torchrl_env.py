"""The TorchRL face of the formation world: an ``EnvBase`` with batch size [B] and two agent groups.

Keys (B environments, N followers): ``("leader", "observation")`` [B, 1, 6],
``("follower", "observation")`` [B, N, 8], ``(group, "action")`` categorical over the 5 rudder actions,
``(group, "eval_reward")`` [B, n, 1] (the paper's evaluation reward, never used for learning: the
algorithms write their own ``(group, "reward")``), ``(group, "position")`` and ``(group, "heading")`` for
plots and experts, root ``done`` / ``terminated`` / ``truncated`` [B, 1], ``success`` [B, 1] and
``end_reason`` [B, 1] (an index into :data:`magaisil.envs.core.END_REASONS`).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from magaisil.envs.config import EnvConfig
from magaisil.envs.core import END_REASONS, FOLLOWER_OBS, LEADER_OBS, FormationCore
from magaisil.envs.geometry import Task

GROUPS = ("leader", "follower")


class FormationEnv(EnvBase):
    """B leader-follower AUV formations stepped together on one :class:`FormationCore`."""

    batch_locked = True

    def __init__(self, task: Task, cfg: EnvConfig, num_envs: int = 1, device: torch.device | str = "cpu",
                 seed: int | None = None) -> None:
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.task, self.cfg = task, cfg
        self.core = FormationCore(task, cfg, num_envs, device)
        self.group_map = {"leader": ["leader_0"], "follower": [f"follower_{i}" for i in range(cfg.num_followers)]}
        self.end_reasons = END_REASONS
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    @property
    def n_actions(self) -> int:
        return self.core.dynamics.n_actions

    def _group_sizes(self) -> dict[str, tuple[int, int]]:
        return {"leader": (1, LEADER_OBS), "follower": (self.core.n_followers, FOLLOWER_OBS)}

    def _make_specs(self) -> None:
        b, dev = self.batch_size[0], self.device
        obs, act, rew = {}, {}, {}
        for group, (n, dim) in self._group_sizes().items():
            obs[group] = Composite(
                observation=Unbounded((b, n, dim), device=dev),
                position=Unbounded((b, n, 2), device=dev),
                heading=Unbounded((b, n), device=dev),
                shape=(b, n),
                device=dev,
            )
            act[group] = Composite(action=Categorical(self.n_actions, (b, n), device=dev), shape=(b, n), device=dev)
            rew[group] = Composite(eval_reward=Unbounded((b, n, 1), device=dev), shape=(b, n), device=dev)
        self.observation_spec = Composite(
            **obs,
            success=Categorical(2, (b, 1), dtype=torch.bool, device=dev),
            end_reason=Categorical(len(END_REASONS), (b, 1), device=dev),
            shape=(b,),
            device=dev,
        )
        self.action_spec = Composite(**act, shape=(b,), device=dev)
        self.reward_spec = Composite(**rew, shape=(b,), device=dev)
        flag = Categorical(2, (b, 1), dtype=torch.bool, device=dev)
        self.done_spec = Composite(done=flag.clone(), terminated=flag.clone(), truncated=flag.clone(), shape=(b,),
                                   device=dev)

    def _observation(self) -> dict[str, TensorDict]:
        c, nf = self.core, self.core.n_followers
        b = self.batch_size[0]
        return {
            "leader": TensorDict(
                {"observation": c.leader_obs, "position": c.position[:, :1], "heading": c.heading[:, :1]},
                batch_size=(b, 1), device=self.device),
            "follower": TensorDict(
                {"observation": c.follower_obs, "position": c.position[:, 1:], "heading": c.heading[:, 1:]},
                batch_size=(b, nf), device=self.device),
        }

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        self.core.reset(None if mask is None else mask.reshape(-1))
        b = self.batch_size[0]
        false = torch.zeros(b, 1, dtype=torch.bool, device=self.device)
        return TensorDict(
            {**self._observation(), "success": false, "end_reason": torch.zeros(b, 1, dtype=torch.int64,
                                                                                device=self.device),
             "done": false, "terminated": false.clone(), "truncated": false.clone()},
            batch_size=self.batch_size, device=self.device)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = torch.cat([tensordict.get(("leader", "action")), tensordict.get(("follower", "action"))], dim=-1)
        out = self.core.step(action)
        obs = self._observation()
        obs["leader"].set("eval_reward", out.eval_reward[:, :1, None])
        obs["follower"].set("eval_reward", out.eval_reward[:, 1:, None])
        term, trunc = out.terminated[:, None], out.truncated[:, None]
        return TensorDict(
            {**obs, "success": out.success[:, None], "end_reason": out.end_reason[:, None],
             "done": term | trunc, "terminated": term, "truncated": trunc},
            batch_size=self.batch_size, device=self.device)

    def _set_seed(self, seed: int | None) -> None:
        self.core.seed(0 if seed is None else seed)
