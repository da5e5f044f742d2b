"""What every algorithm shares: per-group IPPO actor-critics, GAE and clipped-PPO updates.

An algorithm differs from another in a few small hooks, which the training loop calls per batch in this
order: :meth:`Algorithm.update_reward_model`, :meth:`relabel` (the learning reward written into the
batch), :meth:`update_policy` (PPO here) and :meth:`on_episodes` (the batch's finished episodes);
:meth:`warm_start` once before the first rollout. An algorithm may have a pool (``pool_class``,
:mod:`magaisil.algorithms.pool`): each seed's replaces its demonstrations with the seed's own trajectories
(the judge's accepted ones where it :attr:`uses_judge`, from the offer desk just before
:meth:`on_episodes`); a refresh of the demonstrations may be followed by behaviour cloning on them.

Update counts follow the paper per *finished episode* (3 discriminator and 9 generator updates). With B
parallel environments a batch holds ``E = frames / mean episode length`` episodes' worth of data, so a
batch gets ``3 E`` discriminator steps and 9 PPO epochs of ``E`` minibatches each (one minibatch is
about one episode): each episode's worth of data still gets 3 and 9 gradient steps.

Seed batching (:mod:`magaisil.seeding`): an algorithm trains S seeds at once. Its networks are stacked per
seed, its environments are seed-major (seed ``k`` owns environments ``[k B, (k + 1) B)``), and everything
else that belongs to a run is one :class:`~magaisil.algorithms.seed.SeedSlot` per seed (demonstration store,
random streams, pool; :attr:`Algorithm.slots`). ``E`` is per seed
(its own mean episode length), so seeds take different numbers of steps in a batch: the steps run in lock
step, and a seed with fewer steps (or one past its budget, :meth:`Algorithm.freeze`) sits the rest out,
unchanged. Hooks that return metrics return one dict per seed; per-episode hooks take the seed's slot.

``seed_batch_exact`` (the default) makes seed ``k`` of a batch the run ``seed=k`` makes alone, bitwise on
one machine: networks per seed (:class:`~magaisil.models.SeedMLP`), GAE per seed, and each PPO step's
seeds grouped by minibatch size, never padded to another seed's. ``false`` takes the vmapped, padded path.
"""

from __future__ import annotations

from collections.abc import Sequence
from contextlib import nullcontext
from typing import Any, ClassVar

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.objectives.value import GAE

from magaisil.algorithms.pool import NoPool, Pool
from magaisil.algorithms.schedule import SCHEDULE_CLOCK, entropy_coeffs, scheduled
from magaisil.algorithms.seed import SeedSlot
from magaisil.data.demos import DemoStore
from magaisil.data.episode import Episode
from magaisil.models import ActorCriticFactory, ObservationNormalizer, make_seeded_policy
from magaisil.objectives import SeedPPOLoss
from magaisil.seeding import (
    SeedAdam,
    clip_grad_norm_per_seed,
    load_slice,
    only_seeds,
    slice_state,
)

Metrics = list[dict[str, float]]  # one dict per seed


def adam(params: list[nn.Parameter], n_seeds: int, lr: float) -> SeedAdam:
    """Adam per seed over seed-stacked parameters (:class:`magaisil.seeding.SeedAdam`)."""
    return SeedAdam(params, n_seeds, lr=lr)


def per_seed_means(rows: list[torch.Tensor], taken: list[list[bool]], names: list[str]) -> Metrics:
    """``rows`` [K, S] per step and ``taken`` [S] per step -> per seed, the mean of each metric over the
    steps it took (a host sync once per update)."""
    if not rows:
        return []
    values = torch.stack(rows).double()  # [J, K, S]
    mask = torch.tensor(taken, dtype=torch.float64)[:, None, :]  # [J, 1, S]
    means = ((values * mask).sum(0) / mask.sum(0).clamp(min=1)).T.tolist()  # [S, K]
    return [dict(zip(names, m)) for m in means]


class Algorithm:
    """IPPO over the agent groups of a :class:`~magaisil.envs.torchrl_env.FormationEnv`, for S seeds."""

    name: ClassVar[str] = "base"
    config_class: ClassVar[type] = object  # its schema in magaisil.config.ALGO_SCHEMAS
    # Capabilities the loop and the shared code ask about (never the concrete class):
    uses_judge: ClassVar[bool] = False  # True: a judge's accepted trajectories reach the seeds' pools
    uses_ppo: ClassVar[bool] = True  # clipped-PPO updates of the actor-critic from a learning reward
    clones_behaviour: ClassVar[bool] = True  # has BC settings (warm start, BC steps on the store)
    PPO_METRICS: ClassVar[tuple[str, ...]] = ("loss_objective", "loss_critic", "entropy")

    # The pool each seed has (MAGAISIL and filtered BC: the trainer's; GASIL: its top-K; else none).
    pool_class: ClassVar[type[Pool]] = NoPool

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.uses_judge = cls.pool_class.uses_judge  # the judge's trajectories go where the pool takes them

    def __init__(self, cfgs: Sequence[Any], env, stores: Sequence[DemoStore], device: torch.device) -> None:
        """``cfgs`` and ``stores``: one per seed (a solo run: one of each); the seeds share ``algo`` and
        ``model`` (the training loop checks it), read from the first."""
        cfg = cfgs[0]
        self.cfg, self.algo, self.device = cfg, cfg.algo, device
        if len(stores) != len(cfgs):
            raise ValueError(f"{len(stores)} demonstration stores for {len(cfgs)} seeds")
        s = self.n_seeds = len(cfgs)
        if env.batch_size[0] % s:
            raise ValueError(f"env batch {env.batch_size[0]} is not a multiple of the {s} seeds")
        self.groups = list(env.group_map)
        self.slots = [
            SeedSlot(c, k, st, device, self.pool_class(st, self.algo, self.groups))
            for k, (c, st) in enumerate(zip(cfgs, stores))
        ]
        seeds = [slot.seed for slot in self.slots]
        self.exact = bool(cfg.get("seed_batch_exact", True))  # configs saved before the field: exact
        self.n_agents = {g: len(a) for g, a in env.group_map.items()}
        self.obs_dim = {g: env.observation_spec[g, "observation"].shape[-1] for g in self.groups}
        self.n_actions = env.n_actions
        self.normalizers = nn.ModuleDict(
            {g: ObservationNormalizer(self.obs_dim[g], s).to(device) for g in self.groups}
        )
        for g in self.groups:
            for slot in self.slots:
                self.normalizers[g].fit(slot.store.data(g).get("observation").to(device), slot.index)
        factory = ActorCriticFactory.from_config(cfg.model, device, seeds, self.exact)
        self.actors = nn.ModuleDict({g: factory.actor(env, g, self.normalizers[g]) for g in self.groups})
        self.critics = nn.ModuleDict({g: factory.critic(env, g, self.normalizers[g]) for g in self.groups})
        self.policy = make_seeded_policy(dict(self.actors), [slot.action_generator for slot in self.slots])
        # The logits networks (normalizer + stacked MLPs) under the actors, for behaviour cloning.
        self.logits_nets = {g: self.actors[g][0].module for g in self.groups}
        self.ppo_losses: dict[str, SeedPPOLoss] = {}
        if self.uses_ppo:
            self._make_ppo()
        if self.clones_behaviour:
            actor_params = [p for g in self.groups for p in self.actors[g].parameters()]
            self.bc_optimizer = adam(actor_params, s, self.algo.bc_lr)

    def freeze(self, k: int) -> None:
        """Seed ``k`` (its place in the stack) reached its budget: from now on no update changes it."""
        self.slots[k].training = False

    @property
    def active(self) -> torch.Tensor:
        """``[S]`` bool: the seeds still training (each slot's ``training``), the updates' step mask."""
        return torch.tensor([slot.training for slot in self.slots], dtype=torch.bool)

    def _per_seed(self, value: float | Sequence[float]) -> list[float]:
        values = (
            [float(value)] * self.n_seeds if isinstance(value, (int, float)) else [float(v) for v in value]
        )
        if len(values) != self.n_seeds:
            raise ValueError(f"{len(values)} per-seed values for {self.n_seeds} seeds")
        return values

    def _make_ppo(self) -> None:
        """Per group a per-seed clipped-PPO loss and a GAE estimator; one optimiser for actors and critics."""
        ppo = self.algo.ppo
        self.gaes: dict[str, GAE] = {}
        for g in self.groups:
            loss = SeedPPOLoss(
                self.actors[g][0],
                self.critics[g],
                clip_epsilon=ppo.clip_epsilon,
                entropy_coeff=ppo.entropy_coeff,
                critic_coeff=ppo.critic_coeff,
                normalize_advantage=ppo.normalize_advantage,
            )
            keys = {
                "action": (g, "action"),
                "advantage": (g, "advantage"),
                "value_target": (g, "value_target"),
            }
            loss.set_keys(
                observation=(g, "observation"),
                sample_log_prob=(g, "action_log_prob"),
                logits=(g, "logits"),
                value=(g, "state_value"),
                **keys,
            )
            self.ppo_losses[g] = loss
            # Exact: the critic's values are computed per seed first (_gae), and GAE only reads them.
            critic = None if self.exact else self.critics[g]
            gae = GAE(gamma=ppo.gamma, lmbda=ppo.lmbda, value_network=critic)
            gae.set_keys(
                reward=(g, "reward"),
                done=(g, "done"),
                terminated=(g, "terminated"),
                value=(g, "state_value"),
                advantage=(g, "advantage"),
                value_target=(g, "value_target"),
            )
            self.gaes[g] = gae
        self._ppo_keys = sorted({k for loss in self.ppo_losses.values() for k in loss.in_keys}, key=str)
        params = [
            p for g in self.groups for p in (*self.actors[g].parameters(), *self.critics[g].parameters())
        ]
        self.policy_optimizer = adam(params, self.n_seeds, ppo.lr)

    # --- hooks ---------------------------------------------------------------------------------------
    def relabel(self, batch: TensorDictBase) -> None:
        """Write the learning reward ("next", group, "reward") [S B, T, n, 1]."""
        raise NotImplementedError

    def update_reward_model(self, batch: TensorDictBase, episodes_worth: float | Sequence[float]) -> Metrics:
        return [{} for _ in range(self.n_seeds)]

    def on_episodes(self, episodes: list[Episode], slot: SeedSlot) -> dict[str, float]:
        """The seed's episodes that finished in the last batch (after the judge's accepted trajectories
        reached its pool): its pool's reaction and metrics, and behaviour cloning on the demonstrations the
        pool refreshed (the one bc-on-swap path; off in the paper's configuration)."""
        metrics: dict[str, float] = {}
        slot.episodes += len(episodes)
        if slot.pool.on_episodes(episodes) and self.algo.bc_on_swap_steps:
            only = [s is slot for s in self.slots]
            metrics |= self.behaviour_cloning(self.algo.bc_on_swap_steps, "bc_on_swap", only)[slot.index]
        return metrics | slot.pool.metrics()

    def warm_start(self) -> Metrics:
        """Optional behaviour cloning on the demonstrations before any rollout."""
        if not self.clones_behaviour or self.algo.bc_warmstart_steps <= 0:
            return [{} for _ in range(self.n_seeds)]
        return self.behaviour_cloning(self.algo.bc_warmstart_steps, prefix="warmstart")

    # --- shared updates ------------------------------------------------------------------------------
    def _demo_samples(self, group: str, n: int, take: Sequence[bool]) -> tuple[torch.Tensor, torch.Tensor]:
        """``n`` demonstration pairs per seed ``[S, n, obs]``, ``[S, n]``, each from the seed's store and
        stream; a seed that does not ``take`` this step draws nothing (zeros stand in)."""
        obs = torch.zeros(self.n_seeds, n, self.obs_dim[group])
        act = torch.zeros(self.n_seeds, n, dtype=torch.int64)
        for slot, t in zip(self.slots, take):
            if t:
                demo_obs, demo_act = slot.store.sample_pairs(group, n, slot.sample_generator)
                obs[slot.index], act[slot.index] = demo_obs, demo_act.reshape(n)
        return obs.to(self.device), act.to(self.device)

    def behaviour_cloning(
        self, steps: int, prefix: str = "bc", seeds: Sequence[bool] | None = None
    ) -> Metrics:
        """Cross-entropy of the actors on demonstration pairs, ``steps`` minibatches per group, for the
        active seeds (and of those, only ``seeds`` where given). Returns the last step's losses per seed."""
        take = self.active if seeds is None else self.active & torch.as_tensor(seeds, dtype=torch.bool)
        take_list = take.tolist()
        last: dict[str, torch.Tensor] = {}  # detached [S]: one host sync at the end, not one per step
        if not any(take_list):
            return [{} for _ in range(self.n_seeds)]
        weight = take.to(self.device, torch.float32)
        for _ in range(steps):
            loss = torch.zeros((), device=self.device)
            for g in self.groups:
                obs, target = self._demo_samples(g, self.algo.bc_batch_size, take_list)
                n = self.n_agents[g]
                # Straight through the logits network: the same log-likelihood as the actor's
                # Categorical, without building TensorDicts for each step.
                logits = self.logits_nets[g](obs[:, :, None].expand(-1, -1, n, -1))
                ce = nn.functional.cross_entropy(
                    logits.flatten(0, 2), target[:, :, None].expand(-1, -1, n).flatten(), reduction="none"
                ).view(self.n_seeds, -1)
                g_loss = ce.mean(1)
                loss = loss + (g_loss * weight).sum()
                last[f"{prefix}/loss_{g}"] = g_loss.detach()
            self.bc_optimizer.zero_grad()
            loss.backward()
            self.bc_optimizer.step(take)
        values = {k: v.tolist() for k, v in last.items()}
        return [{k: v[i] for k, v in values.items()} if take_list[i] else {} for i in range(self.n_seeds)]

    def _expand_done(self, batch: TensorDictBase) -> None:
        for g in self.groups:
            n = self.n_agents[g]
            for key in ("done", "terminated"):
                flag = batch.get(("next", key))  # [B, T, 1]
                batch.set(("next", g, key), flag.unsqueeze(-2).expand(*flag.shape[:-1], n, 1))

    def _minibatch_plan(self, frames: int, episodes_worth: list[float]) -> list[list[torch.Tensor]]:
        """Per seed, the row indices of each of its PPO steps: 9 epochs of a fresh permutation (from the
        seed's stream) split into ``round(E)`` minibatches. Frozen seeds take none."""
        epochs = self.algo.ppo.updates_per_episode
        plan: list[list[torch.Tensor]] = []
        for slot, e in zip(self.slots, episodes_worth):
            chunks: list[torch.Tensor] = []
            if slot.training:
                n_mb = max(1, round(e))
                for _ in range(epochs):
                    perm = torch.randperm(frames, generator=slot.sample_generator)
                    chunks += list(perm.tensor_split(n_mb))  # exactly n_mb (chunk() may give fewer)
            plan.append(chunks)
        return plan

    def update_policy(self, batch: TensorDictBase, episodes_worth: float | Sequence[float]) -> Metrics:
        """GAE, then per seed 9 PPO epochs of ``round(E_k)`` minibatches (see the module docstring)."""
        ppo, s = self.algo.ppo, self.n_seeds
        self._expand_done(batch)
        if ppo.reward_scale != 1.0:
            for g in self.groups:
                batch.set(("next", g, "reward"), batch.get(("next", g, "reward")) * ppo.reward_scale)
        with torch.no_grad():
            for g in self.groups:
                self._gae(g, batch)
        # Only the keys the losses read travel through the minibatches: the batch, seed-major, flattened
        # once to [S * F] rows; each step gathers its seeds' minibatches (_step_groups, _minibatch).
        flat = batch.select(*self._ppo_keys).reshape(-1)
        frames = flat.shape[0] // s
        plan = self._minibatch_plan(frames, self._per_seed(episodes_worth))
        entropy = entropy_coeffs(ppo, self.slots) if self._scheduled else None
        names = [f"ppo/{k}_{g}" for g in self.groups for k in self.PPO_METRICS]
        rows: list[torch.Tensor] = []
        taken: list[list[bool]] = []
        params = self.policy_optimizer.params
        for j in range(max(len(p) for p in plan)):
            take = [j < len(p) for p in plan]
            loss_total = torch.zeros((), device=self.device)
            row = torch.zeros(len(names), s, device=self.device)
            for group in self._step_groups(plan, j, take):
                mb = self._minibatch(flat, plan, j, group, frames)
                if entropy is not None:
                    for loss in self.ppo_losses.values():
                        loss.entropy_coeff = entropy[group]
                with only_seeds(group) if self.exact else nullcontext():
                    outs = [self.ppo_losses[g](mb) for g in self.groups]
                for out in outs:
                    loss_total = (
                        loss_total + (out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]).sum()
                    )
                row[:, group] = torch.stack([out[m].detach() for out in outs for m in self.PPO_METRICS])
            rows.append(row)
            taken.append(take)
            self.policy_optimizer.zero_grad()
            loss_total.backward()
            clip_grad_norm_per_seed(params, ppo.max_grad_norm, s)
            self.policy_optimizer.step(take)
        means = per_seed_means(rows, taken, names) or [{} for _ in range(s)]  # 0 epochs: GAE only
        counts = [float(len(p)) for p in plan]
        return [m | {"ppo/updates": c} for m, c in zip(means, counts)]

    @property
    def _scheduled(self) -> bool:
        """An entropy schedule runs (its clock is then checkpointed; the paper's checkpoints lack it)."""
        return self.uses_ppo and scheduled(self.algo.ppo)

    def _gae(self, g: str, batch: TensorDictBase) -> None:
        """GAE of group ``g`` into ``batch``. Exact: the critic's values, then GAE on each seed's rows alone
        (torchrl pads the batch's trajectories to its longest, which would mix the seeds' shapes)."""
        if not self.exact:
            self.gaes[g](batch)
            return
        critic, s = self.critics[g], self.n_seeds
        critic(batch)
        critic(batch.get("next"))
        b = batch.shape[0] // s
        keys = [(g, "advantage"), (g, "value_target")]
        parts = [self.gaes[g](batch[k * b : (k + 1) * b].clone(False)).select(*keys) for k in range(s)]
        for key in keys:
            batch.set(key, torch.cat([p.get(key) for p in parts]))

    def _step_groups(self, plan: list[list[torch.Tensor]], j: int, take: list[bool]) -> list[list[int]]:
        """The seeds that take PPO step ``j``: exact, grouped by minibatch size (each group one stacked call,
        none padded); otherwise all in one call, padded to the widest."""
        if not self.exact:
            return [list(range(self.n_seeds))]
        sizes: dict[int, list[int]] = {}
        for k in (k for k, t in enumerate(take) if t):
            sizes.setdefault(len(plan[k][j]), []).append(k)
        return list(sizes.values())

    def _minibatch(self, flat, plan, j: int, group: list[int], frames: int) -> TensorDictBase:
        """Step ``j``'s rows of the seeds in ``group`` as ``[len(group), width]`` with a root ``mask`` of the
        real rows (the fast path's group is every seed, a seed without step ``j`` all masked)."""
        width = max(len(plan[k][j]) for k in group if j < len(plan[k]))
        index = torch.zeros(len(group), width, dtype=torch.int64)
        mask = torch.zeros(len(group), width, dtype=torch.bool)
        for i, k in enumerate(group):
            if j < len(plan[k]):
                rows_k = plan[k][j]
                index[i, : len(rows_k)] = rows_k + k * frames
                mask[i, : len(rows_k)] = True
        mb = flat[index.reshape(-1).to(flat.device)].reshape(len(group), width)
        mb.set("mask", mask.to(self.device))
        return mb

    # --- checkpoints ---------------------------------------------------------------------------------
    def seed_state_dict(self, k: int) -> dict[str, Any]:
        """Seed ``k``'s state, exactly as a solo run of that seed holds it: its slices of the stacked
        networks and optimisers, and its slot's (streams, pool)."""
        s = self.n_seeds
        return (
            {
                "normalizers": slice_state(self.normalizers.state_dict(), k, s),
                "actors": slice_state(self.actors.state_dict(), k, s),
                "critics": slice_state(self.critics.state_dict(), k, s),
                "policy_optimizer": self.policy_optimizer.seed_state_dict(k) if self.uses_ppo else None,
                "bc_optimizer": self.bc_optimizer.seed_state_dict(k) if self.clones_behaviour else None,
            }
            | self.slots[k].state_dict()
            | ({SCHEDULE_CLOCK: self.slots[k].episodes} if self._scheduled else {})
        )

    def load_seed_state_dict(self, k: int, state: dict[str, Any]) -> None:
        s = self.n_seeds
        for name in ("normalizers", "actors", "critics"):
            load_slice(getattr(self, name), state[name], k, s)
        if self.uses_ppo:
            self.policy_optimizer.load_seed_state_dict(k, state["policy_optimizer"])
        if self.clones_behaviour:
            self.bc_optimizer.load_seed_state_dict(k, state["bc_optimizer"])
        self.slots[k].load_state_dict(state)
        if self._scheduled:
            self.slots[k].episodes = int(state[SCHEDULE_CLOCK])
