"""Filtered BC: behaviour cloning on what the trainer accepted, with no PPO and no discriminator.

The trainer judges every episode and the pool swaps the demonstration store exactly as in MAGAISIL; the
actors are trained only by cross-entropy on the current store, as many minibatch steps per episode's worth of
rollouts as the BC baseline takes. It measures what the trainer's filter does on its own, without GAIL.
"""

from __future__ import annotations

from typing import ClassVar

from magaisil.algorithms.bc import BC
from magaisil.algorithms.pool import JudgedPool
from magaisil.config import FilteredBcConfig


class FilteredBC(BC):
    """BC plus the trainer's pool."""

    name: ClassVar[str] = "filtered_bc"
    config_class: ClassVar[type] = FilteredBcConfig
    pool_class: ClassVar[type] = JudgedPool
