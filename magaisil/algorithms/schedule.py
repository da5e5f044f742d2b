"""The entropy schedule (not in the paper; variant ``sharpen``, docs/greedy.md): each seed's coefficient by
the fraction of its own budget it has finished, so that a seed of a batch follows what it would follow alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch

from magaisil.algorithms.seed import SeedSlot

SCHEDULE_CLOCK = "schedule_episodes"  # a scheduled run's checkpoint entry: the episodes its clock has seen


def scheduled(ppo: Any) -> bool:
    """Whether the ``ppo`` config schedules its entropy coefficient (null ``entropy_coeff_final``: constant,
    the paper's setting)."""
    return ppo.get("entropy_coeff_final") is not None


def entropy_coeffs(ppo: Any, slots: Sequence[SeedSlot]) -> torch.Tensor:
    """``[S]`` each seed's coefficient now: ``entropy_coeff`` until the fraction ``entropy_anneal_from`` of
    its budget, then linear to ``entropy_coeff_final`` at its end (a final low-temperature phase when that
    is negative: an entropy penalty)."""
    start = float(ppo.entropy_anneal_from)
    done = torch.tensor([slot.episodes / int(slot.cfg.episodes) for slot in slots])
    ramp = ((done - start) / (1.0 - start)).clamp(0.0, 1.0)
    return ppo.entropy_coeff + (ppo.entropy_coeff_final - ppo.entropy_coeff) * ramp
