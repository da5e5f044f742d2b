"""IPPO on the paper's evaluation rewards: a ceiling that reads what the imitation learners never see."""

from __future__ import annotations

from typing import ClassVar

from tensordict import TensorDictBase

from magaisil.algorithms.base import Algorithm
from magaisil.config import IppoConfig


class IPPO(Algorithm):
    """From scratch: no behaviour cloning, so it is the RL reference, not a BC-initialised policy."""

    name: ClassVar[str] = "ippo"
    config_class: ClassVar[type] = IppoConfig
    clones_behaviour: ClassVar[bool] = False

    def relabel(self, batch: TensorDictBase) -> None:
        for g in self.groups:
            batch.set(("next", g, "reward"), batch.get(("next", g, "eval_reward")))
