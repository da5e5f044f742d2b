"""Trainers that judge each agent's episode trajectory; pick one by name with :func:`make_judge`."""

from __future__ import annotations

import inspect
from typing import Any

from magaisil.checks import unknown_key
from magaisil.judges.asking import AskPolicy, score_for, split_trainer_config
from magaisil.judges.base import Decision, DecisionLog, Judge, Offer, QueuedJudge, make_offers
from magaisil.judges.browser import BrowserJudge
from magaisil.judges.console import ConsoleJudge
from magaisil.judges.desk import OfferDesk
from magaisil.judges.simulated import SimulatedJudge

JUDGES: dict[str, type[Judge]] = {"simulated": SimulatedJudge, "console": ConsoleJudge}
JUDGES["browser"] = BrowserJudge


def make_judge(name: str, **kwargs: Any) -> Judge:
    """Build the judge registered as ``name`` (``conf/trainer/<name>.yaml`` holds its arguments)."""
    if name not in JUDGES:
        raise ValueError(f"trainer name {name!r} is unknown; allowed: {sorted(JUDGES)}")
    cls = JUDGES[name]
    allowed = [p for p in inspect.signature(cls.__init__).parameters if p != "self"]
    unknown = sorted(set(kwargs) - set(allowed))
    if unknown:
        raise unknown_key(f"trainer.{unknown[0]}", allowed)
    return cls(**kwargs)


__all__ = [
    "JUDGES",
    "AskPolicy",
    "ConsoleJudge",
    "Decision",
    "DecisionLog",
    "Judge",
    "Offer",
    "OfferDesk",
    "QueuedJudge",
    "SimulatedJudge",
    "make_judge",
    "make_offers",
    "score_for",
    "split_trainer_config",
]
