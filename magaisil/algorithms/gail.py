"""Discriminator-rewarded algorithms: MAGAIL, MAGAISIL (MAGAIL + the trainer's pool) and GASIL.

Each agent group has its own discriminator D_g(o, a), trained to tell the demonstration store's pairs
(label 1) from the group's own pairs (label 0); the learning reward is r = -log(1 - D_g(o, a)) (paper
Eq. 5). None of them reads the evaluation rewards, except GASIL, whose very point is to rank its own
episodes by them, and the simulated trainer, who stands in for a person's eyes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn

from magaisil.algorithms.base import Algorithm, Metrics, adam, per_seed_means
from magaisil.algorithms.pool import JudgedPool
from magaisil.algorithms.seed import SeedSlot
from magaisil.algorithms.topk import TopKPool
from magaisil.config import GasilConfig, MagailConfig, MagaisilConfig
from magaisil.data.demos import DemoStore
from magaisil.data.episode import AgentTrajectory
from magaisil.discriminator import make_discriminator
from magaisil.objectives import GAILDiscriminatorLoss
from magaisil.seeding import load_slice, slice_state


class MAGAIL(Algorithm):
    name: ClassVar[str] = "magail"
    config_class: ClassVar[type] = MagailConfig

    def __init__(self, cfgs: Sequence[Any], env, stores: Sequence[DemoStore], device: torch.device) -> None:
        super().__init__(cfgs, env, stores, device)
        d = self.algo.discriminator
        self.discriminators = nn.ModuleDict(
            {
                g: make_discriminator(
                    group=g,
                    obs_dim=self.obs_dim[g],
                    n_actions=self.n_actions,
                    normalizer=self.normalizers[g],
                    hidden=tuple(d.hidden),
                    spectral_norm=d.spectral_norm,
                    seeds=[slot.seed for slot in self.slots],
                    device=device,
                    exact=self.exact,
                )
                for g in self.groups
            }
        )
        self.gail_losses: dict[str, GAILDiscriminatorLoss] = {}
        for g in self.groups:
            loss = GAILDiscriminatorLoss(
                self.discriminators[g],
                gradient_penalty=d.gradient_penalty,
                generators=[slot.sample_generator for slot in self.slots],  # the penalty's pairs, per seed
            )
            loss.set_keys(
                agent_observation=("agent", g, "observation"),
                agent_action=("agent", g, "action"),
                expert_observation=("expert", g, "observation"),
                expert_action=("expert", g, "action"),
                observation=(g, "observation"),
                action=(g, "action"),
                reward=("next", g, "reward"),
            )
            self.gail_losses[g] = loss
        # The normalizers hold buffers only: these are the discriminators' MLP bodies.
        params = [p for disc in self.discriminators.values() for p in disc.parameters()]
        self.disc_optimizer = adam(params, self.n_seeds, d.lr)

    _DISC_METRICS = ("loss_discriminator", "accuracy_expert", "accuracy_agent", "d_expert", "d_agent")

    def update_reward_model(self, batch: TensorDictBase, episodes_worth: float | Sequence[float]) -> Metrics:
        """Per seed ``3 * E_k`` steps on N rollout pairs against N demonstration pairs per group.

        Metrics stay detached tensors until one reduction at the end (a single host sync per update).
        """
        d, s = self.algo.discriminator, self.n_seeds
        steps = [
            max(1, round(d.updates_per_episode * e)) if d.updates_per_episode and slot.training else 0
            for e, slot in zip(self._per_seed(episodes_worth), self.slots)
        ]
        if not max(steps):
            return [{} for _ in range(s)]
        flat = {  # each seed's rollout pairs: [S, rows, obs], [S, rows]
            g: (
                batch.get((g, "observation")).reshape(s, -1, self.obs_dim[g]),
                batch.get((g, "action")).reshape(s, -1),
            )
            for g in self.groups
        }
        seed_rows = torch.arange(s)[:, None]
        rows: list[torch.Tensor] = []
        taken: list[list[bool]] = []
        for j in range(max(steps)):
            take = [j < n for n in steps]
            active = torch.tensor(take)
            weight = active.to(self.device, torch.float32)
            loss = torch.zeros((), device=self.device)
            row = []
            for g in self.groups:
                obs, act = flat[g]
                idx = torch.stack(
                    [
                        torch.randint(obs.shape[1], (d.batch_size,), generator=slot.sample_generator)
                        if t
                        else torch.zeros(d.batch_size, dtype=torch.int64)
                        for slot, t in zip(self.slots, take)
                    ]
                ).to(obs.device)
                expert_obs, expert_act = self._demo_samples(g, d.batch_size, take)
                td = TensorDict(
                    {
                        "agent": {g: {"observation": obs[seed_rows, idx], "action": act[seed_rows, idx]}},
                        "expert": {g: {"observation": expert_obs, "action": expert_act}},
                        "active": active,
                    },
                    batch_size=[s],
                )
                out = self.gail_losses[g](td)
                loss = loss + ((out["loss_discriminator"] + out["loss_gradient_penalty"]) * weight).sum()
                row.extend(out[m].detach() for m in self._DISC_METRICS)
            self.disc_optimizer.zero_grad()
            loss.backward()
            self.disc_optimizer.step(take)
            rows.append(torch.stack(row))
            taken.append(take)
        names = [f"disc/{k}_{g}" for g in self.groups for k in self._DISC_METRICS]
        means = per_seed_means(rows, taken, names)
        return [m if n else {} for m, n in zip(means, steps)]

    def relabel(self, batch: TensorDictBase) -> None:
        for g in self.groups:
            self.gail_losses[g].reward(batch)

    # --- the query budget's discriminator selector (magaisil.judges.asking) ---
    @torch.no_grad()
    def expert_likeness(self, traj: AgentTrajectory, slot: SeedSlot) -> float:
        """Mean logit of the agent group's own discriminator (``slot``'s seed's) on the trajectory's
        (o, a) pairs: how expert-like it finds them. Reads observations and actions only, never the
        evaluation reward. The pairs go to every seed's network (the stacked call) and the slot's row of
        the stacked logits is read."""
        disc = self.discriminators[traj.group]
        obs_key, act_key = disc.in_keys
        obs = torch.as_tensor(traj.observations, dtype=torch.float32, device=self.device)
        act = torch.as_tensor(traj.actions, dtype=torch.long, device=self.device)
        s = self.n_seeds
        td = TensorDict(
            {obs_key: obs.expand(s, *obs.shape), act_key: act.expand(s, *act.shape)},
            batch_size=[s, obs.shape[0]],
            device=self.device,
        )
        return float(disc(td).get(disc.out_keys[0])[slot.index].mean())

    def seed_state_dict(self, k: int) -> dict[str, Any]:
        return super().seed_state_dict(k) | {
            "discriminators": slice_state(self.discriminators.state_dict(), k, self.n_seeds),
            "disc_optimizer": self.disc_optimizer.seed_state_dict(k),
        }

    def load_seed_state_dict(self, k: int, state: dict[str, Any]) -> None:
        super().load_seed_state_dict(k, state)
        load_slice(self.discriminators, state["discriminators"], k, self.n_seeds)
        self.disc_optimizer.load_seed_state_dict(k, state["disc_optimizer"])


class MAGAISIL(MAGAIL):
    """MAGAIL plus the trainer's pool (paper Fig. 1): the trajectories the trainer accepts fill each seed's
    pool, and a full pool replaces its group's demonstrations (:class:`~magaisil.algorithms.pool.JudgedPool`).

    The offers themselves (pending, decided, the decision log after a resume) are the offer desk's
    (:mod:`magaisil.judges.desk`).
    """

    name: ClassVar[str] = "magaisil"
    config_class: ClassVar[type] = MagaisilConfig
    pool_class: ClassVar[type] = JudgedPool


class GASIL(MAGAIL):
    """MAGAIL imitating its own top-K episodes by evaluation return (Guo et al. 2018; the top-K pool)."""

    name: ClassVar[str] = "gasil"
    config_class: ClassVar[type] = GasilConfig
    pool_class: ClassVar[type] = TopKPool
