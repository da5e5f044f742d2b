"""One seed's part of an algorithm: everything a run owns besides its slice of the stacked networks.

A seed batch (:mod:`magaisil.seeding`) stacks the networks per seed; what else belongs to a seed's run
(its config, demonstration store, random streams and pool) lives in one :class:`SeedSlot`, built complete
and checkpointed by itself, so that nothing is kept in parallel lists indexed by seed. A solo run is a
batch of one slot. The training loop's :class:`~magaisil.training.seedrun.SeedRun` holds the slot.
"""

from __future__ import annotations

from typing import Any

import torch

from magaisil.algorithms.pool import Pool
from magaisil.data.demos import DemoStore
from magaisil.seeding import generators


class SeedSlot:
    """Seed ``seed``'s store, streams and pool (``index``: its place in the stack); ``training`` until the
    seed reaches its budget (:meth:`~magaisil.algorithms.base.Algorithm.freeze`), after which no update
    changes its slice of the networks."""

    def __init__(self, cfg: Any, index: int, store: DemoStore, device: torch.device, pool: Pool) -> None:
        self.cfg, self.index, self.seed = cfg, index, int(cfg.seed)
        self.store, self.pool = store, pool
        self.training = True
        self.episodes = 0  # finished episodes seen (Algorithm.on_episodes): the entropy schedule's clock
        # Random streams: rollout actions, and the updates' minibatches and demonstration draws.
        self.action_generator = generators([self.seed], "actions", device)[0]
        self.sample_generator = torch.Generator().manual_seed(self.seed)

    def state_dict(self) -> dict[str, Any]:
        """The slot's part of the seed's ``algorithm`` checkpoint entry (its keys are those of the
        checkpoints written before the slot existed)."""
        state = {
            "sample_generator": self.sample_generator.get_state(),
            "action_generator": self.action_generator.get_state(),
        }
        return state | self.pool.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.sample_generator.set_state(state["sample_generator"])
        self.action_generator.set_state(state["action_generator"])
        self.pool.load_state_dict(state)
