"""The TorchRL face of the formation world: an ``EnvBase`` with batch size [B] and two agent groups.

Keys (B environments, N followers), as torchrl's multi-agent wrappers (VMAS) and losses name them:
``("leader", "observation")`` [B, 1, 6], ``("follower", "observation")`` [B, N, 8], ``(group, "action")``
categorical over the 5 rudder actions (index i is :attr:`FormationEnv.action_names` [i]: turn_left_1,
turn_left_2, go_straight, turn_right_1, turn_right_2 by default, conf/env/default.yaml),
``(group, "eval_reward")`` [B, n, 1] (the paper's evaluation reward, never used for learning: the
algorithms write their own ``(group, "reward")``; :func:`eval_reward_as_reward` copies it there for
torchrl's own losses), ``(group, "position")`` and ``(group, "heading")`` for plots and experts,
``done`` / ``terminated`` / ``truncated`` at the root [B, 1] and in each group [B, n, 1] (the root's,
broadcast: an episode ends for the whole formation), ``success`` [B, 1] and ``end_reason`` [B, 1], a
categorical index whose names are :attr:`FormationEnv.end_reasons` (:data:`magaisil.envs.core.END_REASONS`:
``env.end_reasons[8] == "heading_deviation"``; MLflow logs the counts under these names, ``end.<name>``).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import EnvBase, RenameTransform, TransformedEnv

from magaisil.envs.config import EnvConfig
from magaisil.envs.core import END_REASONS, FOLLOWER_OBS, LEADER_OBS, FormationCore
from magaisil.envs.geometry import Task

GROUPS = ("leader", "follower")
FLAGS = ("done", "terminated", "truncated")  # at the root [B, 1] and in each group [B, n, 1]


class FormationEnv(EnvBase):
    """B leader-follower AUV formations stepped together on one :class:`FormationCore`."""

    batch_locked = True

    def __init__(
        self,
        task: Task,
        cfg: EnvConfig,
        num_envs: int = 1,
        device: torch.device | str = "cpu",
        seed: int | None = None,
    ) -> None:
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.task, self.cfg = task, cfg
        self.core = FormationCore(task, cfg, num_envs, device)
        followers = [f"follower_{i}" for i in range(cfg.num_followers)]
        self.group_map = {"leader": ["leader_0"], "follower": followers}
        self.end_reasons: tuple[str, ...] = END_REASONS  # end_reason i is named end_reasons[i]
        self._group_batch = {g: torch.Size([num_envs, n]) for g, (n, _) in self._group_sizes().items()}
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    @property
    def n_actions(self) -> int:
        return self.core.dynamics.n_actions

    @property
    def action_names(self) -> tuple[str, ...]:
        """What each index of ``(group, "action")`` does, e.g. ``action_names[2] == "go_straight"``."""
        return tuple(self.cfg.actions.names)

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
            action = Categorical(self.n_actions, (b, n), device=dev)
            act[group] = Composite(action=action, shape=(b, n), device=dev)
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
        # Root flags [B, 1] and, as torchrl's multi-agent losses and GAE read them, each group's [B, n, 1]
        # (the root ones broadcast over the group's agents: an episode ends for the whole formation).
        done: dict[str, Composite | Categorical] = {}
        for group, (n, _) in self._group_sizes().items():
            flag = Categorical(2, (b, n, 1), dtype=torch.bool, device=dev)
            done[group] = Composite({k: flag.clone() for k in FLAGS}, shape=(b, n), device=dev)
        flag = Categorical(2, (b, 1), dtype=torch.bool, device=dev)
        self.done_spec = Composite(**done, **{k: flag.clone() for k in FLAGS}, shape=(b,), device=dev)

    def _groups(
        self,
        leader_obs: torch.Tensor,
        follower_obs: torch.Tensor,
        flags: dict[str, torch.Tensor],
        reward: torch.Tensor | None = None,
    ) -> dict[str, TensorDict]:
        """The two group sub-tensordicts of the current state: observations, poses, the root ``flags``
        [B, 1] broadcast to the group's [B, n, 1], and ``eval_reward`` from [B, A] after a step.

        Built unchecked (``TensorDict._new_unsafe``, as TorchRL's own wrappers do): every entry is made here
        with its spec's shape and device, and the checks of ``TensorDict(...)`` would cost more than the
        physics at B=1.
        """
        pos, head = self.core.position, self.core.heading
        parts = {
            "leader": {"observation": leader_obs, "position": pos[:, :1], "heading": head[:, :1]},
            "follower": {"observation": follower_obs, "position": pos[:, 1:], "heading": head[:, 1:]},
        }
        if reward is not None:
            reward = reward[..., None]
            parts["leader"]["eval_reward"], parts["follower"]["eval_reward"] = reward[:, :1], reward[:, 1:]
        new, dev, sizes = TensorDict._new_unsafe, self.device, self._group_batch
        out = {}
        for group, entries in parts.items():
            shape = sizes[group]
            entries |= {k: v[:, None].expand(*shape, 1) for k, v in flags.items()}
            out[group] = new(entries, batch_size=shape, device=dev, nested=False)
        return out

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        c = self.core
        c.reset(None if mask is None else mask.reshape(-1))
        b = self.batch_size[0]
        false = torch.zeros(b, 1, dtype=torch.bool, device=self.device)
        flags = dict.fromkeys(FLAGS, false)
        out = self._groups(c.leader_obs, c.follower_obs, flags)
        out["end_reason"] = torch.zeros(b, 1, dtype=torch.int64, device=self.device)
        out.update(success=false, done=false.clone(), terminated=false.clone(), truncated=false.clone())
        return TensorDict._new_unsafe(out, batch_size=self.batch_size, device=self.device, nested=False)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        leader, follower = tensordict.get(("leader", "action")), tensordict.get(("follower", "action"))
        out = self.core.step(torch.cat([leader, follower], dim=-1))
        flags = {
            "done": out.done[:, None],
            "terminated": out.terminated[:, None],
            "truncated": out.truncated[:, None],
        }
        data = self._groups(out.leader_obs, out.follower_obs, flags, out.eval_reward)
        data.update(success=out.success[:, None], end_reason=out.end_reason[:, None], **flags)
        return TensorDict._new_unsafe(data, batch_size=self.batch_size, device=self.device, nested=False)

    def _step_proc_data(self, next_tensordict_out: TensorDictBase) -> TensorDictBase:
        """Skip EnvBase's reward reshaping and done completion: ``_step`` already writes every reward and
        done entry at its spec's shape, and those no-op checks cost a tenth of a step at B=1."""
        if self.run_type_checks:
            return super()._step_proc_data(next_tensordict_out)
        return next_tensordict_out

    def _set_seed(self, seed: int | None) -> None:
        self.core.seed(0 if seed is None else seed)


def eval_reward_as_reward(env: FormationEnv) -> TransformedEnv:
    """``env`` with each group's ``(group, "reward")`` [B, n, 1], a copy of its ``eval_reward``, specs
    included: torchrl's GAE and a MAPPO / IPPO ``ClipPPOLoss`` then run with their multi-agent keys
    (``reward=(group, "reward")``, ``done=(group, "done")``, ...) and no remapping. Opt-in, as the paper
    never learns from the evaluation reward (the project's algorithms write their own learning reward)."""
    groups = list(env.group_map)
    copy = RenameTransform(
        [(g, "eval_reward") for g in groups], [(g, "reward") for g in groups], create_copy=True
    )
    return TransformedEnv(env, copy)
