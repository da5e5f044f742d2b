"""Behaviour cloning: the actors learn the demonstrations' actions by cross-entropy, no RL at all."""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

from tensordict import TensorDictBase

from magaisil.algorithms.base import Algorithm, Metrics
from magaisil.config import BcConfig


class BC(Algorithm):
    name: ClassVar[str] = "bc"
    config_class: ClassVar[type] = BcConfig
    uses_ppo: ClassVar[bool] = False

    def relabel(self, batch: TensorDictBase) -> None:
        """BC needs no reward: rollouts only measure the policy."""

    def update_policy(self, batch: TensorDictBase, episodes_worth: float | Sequence[float]) -> Metrics:
        """As many minibatch steps per episode's worth of rollouts as PPO would take, to compare fairly:
        per seed its own count, so the seeds with more steps go on alone."""
        steps = [max(1, round(self.algo.updates_per_episode * e)) for e in self._per_seed(episodes_worth)]
        out: Metrics = [{} for _ in steps]
        done = 0
        for n in sorted(set(steps)):  # lock step: every seed that still has steps takes the next n - done
            take = [m >= n for m in steps]
            for seed_out, m in zip(out, self.behaviour_cloning(n - done, seeds=take)):
                seed_out |= m
            done = n
        return out
