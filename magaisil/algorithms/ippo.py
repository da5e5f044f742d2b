"""IPPO on the paper's evaluation rewards: a ceiling that reads what the imitation learners never see."""

from __future__ import annotations

from typing import ClassVar

from tensordict import TensorDictBase

from magaisil.algorithms.base import Algorithm


class IPPO(Algorithm):
    name: ClassVar[str] = "ippo"

    def relabel(self, batch: TensorDictBase) -> None:
        for g in self.groups:
            batch.set(("next", g, "reward"), batch.get(("next", g, "eval_reward")))
