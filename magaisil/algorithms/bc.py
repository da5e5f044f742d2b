"""Behaviour cloning: the actors learn the demonstrations' actions by cross-entropy, no RL at all."""

from __future__ import annotations

from typing import ClassVar

from tensordict import TensorDictBase

from magaisil.algorithms.base import Algorithm
from magaisil.config import BcConfig


class BC(Algorithm):
    name: ClassVar[str] = "bc"
    config_class: ClassVar[type] = BcConfig
    uses_ppo: ClassVar[bool] = False

    def relabel(self, batch: TensorDictBase) -> None:
        """BC needs no reward: rollouts only measure the policy."""

    def update_policy(self, batch: TensorDictBase, episodes_worth: float) -> dict[str, float]:
        """As many minibatch steps per episode's worth of rollouts as PPO would take, to compare fairly."""
        steps = max(1, round(self.algo.updates_per_episode * episodes_worth))
        return self.behaviour_cloning(steps)
