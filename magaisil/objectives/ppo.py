"""Clipped PPO of one agent group, reduced per seed: S seed-stacked actor-critics in one minibatch.

torchrl's ``ClipPPOLoss`` reduces its losses, its advantage standardisation and its entropy over the whole
minibatch; with a seed axis that is a reduction *across* seeds, and a seed with fewer minibatches than the
others would need padding it does not know about. This module computes the same clipped objective
(Schulman et al. 2017, as ``ClipPPOLoss`` does: ratio clipped to ``[log1p(-eps), log1p(eps)]`` in log space,
smooth-L1 critic loss, no value clipping, entropy bonus) element-wise and averages each seed over its own
valid rows only (``mask``). The advantage is standardised per seed over its valid rows (torchrl's masked
standardisation: population std, clamped at 1e-4). Every output is ``[S]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule


class SeedPPOLoss(LossModule):
    """Per-seed clipped PPO losses of one group. Input: a minibatch TensorDict ``[S, M]`` whose group entries
    are ``[S, M, n_agents, ...]`` and whose root ``mask`` ``[S, M]`` marks each seed's real rows.

    Args:
        actor_logits: ``TensorDictModule`` observation -> logits (seed-stacked ``SeedMLP``).
        critic: ``TensorDictModule`` observation -> state value.

    ``entropy_coeff`` may be replaced by a ``[S]`` tensor between steps (one coefficient per seed of the
    minibatch: the algorithm's entropy schedule).
    """

    @dataclass
    class _AcceptedKeys:
        """The tensordict keys this loss reads (full nested keys)."""

        observation: NestedKey = "observation"
        action: NestedKey = "action"
        sample_log_prob: NestedKey = "action_log_prob"
        advantage: NestedKey = "advantage"
        value_target: NestedKey = "value_target"
        logits: NestedKey = "logits"
        value: NestedKey = "state_value"
        mask: NestedKey = "mask"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    out_keys = ["loss_objective", "loss_critic", "loss_entropy", "entropy"]

    def __init__(
        self,
        actor_logits: TensorDictModule,
        critic: TensorDictModule,
        *,
        clip_epsilon: float,
        entropy_coeff: float,
        critic_coeff: float,
        normalize_advantage: bool,
    ) -> None:
        super().__init__()
        self.actor_logits, self.critic = actor_logits, critic
        self.clip_bounds = (math.log1p(-clip_epsilon), math.log1p(clip_epsilon))
        self.entropy_coeff, self.critic_coeff = float(entropy_coeff), float(critic_coeff)
        self.normalize_advantage = bool(normalize_advantage)

    @property
    def functional(self) -> bool:
        return False

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        """The value estimator (GAE) is the algorithm's: nothing to forward."""

    @property
    def in_keys(self) -> list[NestedKey]:
        k = self.tensor_keys
        return [k.observation, k.action, k.sample_log_prob, k.advantage, k.value_target]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        k = self.tensor_keys
        mask = tensordict.get(k.mask)  # [S, M]
        adv = tensordict.get(k.advantage)[..., 0]  # [S, M, n]
        w = mask[..., None].expand_as(adv).to(adv.dtype)
        count = w.sum((1, 2)).clamp_min(1)

        def mean(x: torch.Tensor) -> torch.Tensor:  # per seed over its valid elements
            return torch.where(w > 0, x, torch.zeros_like(x)).sum((1, 2)) / count

        if self.normalize_advantage:
            loc = mean(adv)[:, None, None]
            scale = mean((adv - loc) ** 2).sqrt().clamp_min(1e-4)[:, None, None]
            adv = (adv - loc) / scale
        td = tensordict.select(k.observation)
        logits = self.actor_logits(td).get(k.logits)
        log_p = torch.log_softmax(logits, -1)
        action = tensordict.get(k.action)
        new_lp = log_p.gather(-1, action[..., None])[..., 0]
        log_w = new_lp - tensordict.get(k.sample_log_prob)
        gain = torch.minimum(log_w.exp() * adv, log_w.clamp(*self.clip_bounds).exp() * adv)
        entropy = mean(-(log_p.exp() * log_p).sum(-1))
        value = self.critic(td).get(k.value)[..., 0]
        target = tensordict.get(k.value_target)[..., 0]
        return TensorDict(
            {
                "loss_objective": mean(-gain),
                "loss_critic": self.critic_coeff * mean(F.smooth_l1_loss(value, target, reduction="none")),
                "loss_entropy": -self.entropy_coeff * entropy,
                "entropy": entropy.detach(),
            },
            batch_size=[mask.shape[0]],
        )
