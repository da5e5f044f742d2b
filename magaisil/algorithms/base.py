"""What every algorithm shares: per-group IPPO actor-critics, GAE and clipped-PPO updates.

An algorithm differs from another in a few small hooks, which the training loop calls per batch in this
order: :meth:`Algorithm.update_reward_model`, :meth:`relabel` (the learning reward written into the
batch), :meth:`update_policy` (PPO here) and :meth:`on_episodes` (the batch's finished episodes);
:meth:`warm_start` once before the first rollout. An algorithm that declares :attr:`uses_judge` also
receives the trajectories its judge accepts (:meth:`accept`, from the offer desk, just before
:meth:`on_episodes`), and :meth:`reference_episode` tells the plots what its demonstrations are now.

Update counts follow the paper per *finished episode* (3 discriminator and 9 generator updates). With B
parallel environments a batch holds ``E = frames / mean episode length`` episodes' worth of data, so a
batch gets ``3 E`` discriminator steps and 9 PPO epochs of ``E`` minibatches each (one minibatch is
about one episode): each episode's worth of data still gets 3 and 9 gradient steps.
"""

from __future__ import annotations

from typing import Any, ClassVar

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.objectives import ClipPPOLoss, ValueEstimators

from magaisil.data.demos import DemoStore
from magaisil.data.episode import Episode
from magaisil.judges.base import Offer
from magaisil.models import ActorCriticFactory, ObservationNormalizer, make_policy


def adam(params: list[nn.Parameter], lr: float) -> torch.optim.Adam:
    """Adam with the fused kernel: one call for all of these small tensors (6x faster per step on CPU)."""
    return torch.optim.Adam(params, lr=lr, fused=True)


class Algorithm:
    """IPPO over the agent groups of a :class:`~magaisil.envs.torchrl_env.FormationEnv`."""

    name: ClassVar[str] = "base"
    config_class: ClassVar[type] = object  # its schema in magaisil.config.ALGO_SCHEMAS
    # Capabilities the loop and the shared code ask about (never the concrete class):
    uses_judge: ClassVar[bool] = False  # True: a judge's accepted trajectories reach :meth:`accept`
    uses_ppo: ClassVar[bool] = True  # clipped-PPO updates of the actor-critic from a learning reward
    clones_behaviour: ClassVar[bool] = True  # has BC settings (warm start, BC steps on the store)
    PPO_METRICS: ClassVar[tuple[str, ...]] = ("loss_objective", "loss_critic", "entropy")

    def __init__(self, cfg: Any, env, store: DemoStore, device: torch.device) -> None:
        self.cfg, self.algo, self.store, self.device = cfg, cfg.algo, store, device
        self.groups = list(env.group_map)
        self.n_agents = {g: len(a) for g, a in env.group_map.items()}
        self.obs_dim = {g: env.observation_spec[g, "observation"].shape[-1] for g in self.groups}
        self.n_actions = env.n_actions
        self.normalizers = nn.ModuleDict(
            {g: ObservationNormalizer(self.obs_dim[g]).to(device) for g in self.groups}
        )
        for g in self.groups:
            self.normalizers[g].fit(store.data(g).get("observation").to(device))
        factory = ActorCriticFactory.from_config(cfg.model, device)
        self.actors = nn.ModuleDict({g: factory.actor(env, g, self.normalizers[g]) for g in self.groups})
        self.critics = nn.ModuleDict({g: factory.critic(env, g, self.normalizers[g]) for g in self.groups})
        self.policy = make_policy(dict(self.actors))
        self.ppo_losses: dict[str, ClipPPOLoss] = {}
        if self.uses_ppo:
            self._make_ppo()
        if self.clones_behaviour:
            actor_params = [p for g in self.groups for p in self.actors[g].parameters()]
            self.bc_optimizer = adam(list(dict.fromkeys(actor_params)), lr=self.algo.bc_lr)
        # The logits networks (normalizer + MultiAgentMLP) under the actors, for behaviour cloning.
        self.logits_nets = {g: self.actors[g][0].module for g in self.groups}
        self.sample_generator = torch.Generator().manual_seed(int(cfg.seed))

    def _make_ppo(self) -> None:
        """One ClipPPOLoss per group (GAE value estimator) and one optimiser for actors and critics."""
        ppo = self.algo.ppo
        for g in self.groups:
            loss = ClipPPOLoss(
                self.actors[g],
                self.critics[g],
                clip_epsilon=ppo.clip_epsilon,
                entropy_coeff=ppo.entropy_coeff,
                critic_coeff=ppo.critic_coeff,
                normalize_advantage=ppo.normalize_advantage,
                functional=False,  # our actors and critics are the live modules: no parameter swapping
            )
            loss.set_keys(
                reward=(g, "reward"),
                action=(g, "action"),
                sample_log_prob=(g, "action_log_prob"),
                value=(g, "state_value"),
                advantage=(g, "advantage"),
                value_target=(g, "value_target"),
                done=(g, "done"),
                terminated=(g, "terminated"),
            )
            loss.make_value_estimator(ValueEstimators.GAE, gamma=ppo.gamma, lmbda=ppo.lmbda)
            self.ppo_losses[g] = loss
        self._ppo_keys = sorted(
            {k for loss in self.ppo_losses.values() for k in loss.in_keys}
            | {(g, key) for g in self.groups for key in ("advantage", "value_target")},
            key=str,
        )
        params = [
            p for g in self.groups for p in (*self.actors[g].parameters(), *self.critics[g].parameters())
        ]
        self.policy_optimizer = adam(list(dict.fromkeys(params)), lr=ppo.lr)

    # --- hooks ---------------------------------------------------------------------------------------
    def relabel(self, batch: TensorDictBase) -> None:
        """Write the learning reward ("next", group, "reward") [B, T, n, 1]."""
        raise NotImplementedError

    def update_reward_model(self, batch: TensorDictBase, episodes_worth: float) -> dict[str, float]:
        return {}

    def on_episodes(self, episodes: list[Episode]) -> dict[str, float]:
        """React to the episodes that finished in the last batch (judge, pool, top-K...)."""
        return {}

    def accept(self, offer: Offer, agent_index: int) -> dict[str, float]:
        """Take one trajectory the judge accepted (only called when :attr:`uses_judge` is true)."""
        raise NotImplementedError(f"algorithm {self.name!r} takes no judged trajectories (uses_judge false)")

    def reference_episode(self, initial: Episode | None) -> Episode | None:
        """The demonstration episode plots compare against: the shipped one unless the algorithm has
        replaced its demonstrations."""
        return initial

    def warm_start(self) -> dict[str, float]:
        """Optional behaviour cloning on the demonstrations before any rollout."""
        if not self.clones_behaviour:
            return {}
        steps = self.algo.bc_warmstart_steps
        return self.behaviour_cloning(steps, prefix="warmstart") if steps > 0 else {}

    # --- shared updates ------------------------------------------------------------------------------
    def behaviour_cloning(self, steps: int, prefix: str = "bc") -> dict[str, float]:
        """Cross-entropy of the actors on demonstration pairs, ``steps`` minibatches per group."""
        last: dict[str, torch.Tensor] = {}  # detached: one host sync at the end, not one per step
        for _ in range(steps):
            loss = torch.zeros((), device=self.device)
            for g in self.groups:
                demo = self.store.sample(g, self.algo.bc_batch_size, self.sample_generator).to(self.device)
                n = self.n_agents[g]
                # Straight through the logits network: the same log-likelihood as the actor's
                # Categorical, without building TensorDicts for each step.
                logits = self.logits_nets[g](demo.get("observation")[:, None].expand(-1, n, -1))
                target = demo.get("action")[:, None].expand(-1, n)
                g_loss = nn.functional.cross_entropy(logits.flatten(0, 1), target.flatten())
                loss = loss + g_loss
                last[f"{prefix}/loss_{g}"] = g_loss.detach()
            self.bc_optimizer.zero_grad()
            loss.backward()
            self.bc_optimizer.step()
        return {k: float(v) for k, v in last.items()}  # the last step's losses

    def _expand_done(self, batch: TensorDictBase) -> None:
        for g in self.groups:
            n = self.n_agents[g]
            for key in ("done", "terminated"):
                flag = batch.get(("next", key))  # [B, T, 1]
                batch.set(("next", g, key), flag.unsqueeze(-2).expand(*flag.shape[:-1], n, 1))

    def update_policy(self, batch: TensorDictBase, episodes_worth: float) -> dict[str, float]:
        """GAE, then 9 PPO epochs of ``episodes_worth`` minibatches (see the module docstring)."""
        ppo = self.algo.ppo
        self._expand_done(batch)
        if ppo.reward_scale != 1.0:
            for g in self.groups:
                batch.set(("next", g, "reward"), batch.get(("next", g, "reward")) * ppo.reward_scale)
        with torch.no_grad():
            for g in self.groups:
                self.ppo_losses[g].value_estimator(batch)
        # Only the keys the losses read travel through the minibatches, and each epoch gathers the batch
        # once in shuffled order and then slices it: per-minibatch TensorDict indexing was a third of the
        # PPO phase. The minibatches hold the same samples in the same order as indexing by perm chunks.
        flat = batch.select(*self._ppo_keys).reshape(-1)
        n_mb = max(1, round(episodes_worth))
        # Metrics stay detached tensors, one row per minibatch, reduced once per update (torchrl's
        # mappo_ippo pattern): no host sync per minibatch.
        names = [f"ppo/{k}_{g}" for g in self.groups for k in self.PPO_METRICS]
        rows: list[torch.Tensor] = []
        for _ in range(ppo.updates_per_episode):
            perm = torch.randperm(flat.shape[0], device=flat.device)
            sizes = [len(c) for c in perm.tensor_split(n_mb)]  # exactly n_mb (chunk() may give fewer)
            for mb in flat[perm].split(sizes):
                loss_total = torch.zeros((), device=self.device)
                row = []
                for g in self.groups:
                    out = self.ppo_losses[g](mb)
                    loss_total = loss_total + out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                    row += [out[k].detach() for k in self.PPO_METRICS]
                rows.append(torch.stack(row))
                self.policy_optimizer.zero_grad()
                loss_total.backward()
                nn.utils.clip_grad_norm_(self.policy_optimizer.param_groups[0]["params"], ppo.max_grad_norm)
                self.policy_optimizer.step()
        means = torch.stack(rows).double().mean(0).tolist() if rows else []  # 0 epochs: GAE only
        return dict(zip(names, means)) | {"ppo/updates": float(len(rows))}

    # --- checkpoints ---------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "normalizers": self.normalizers.state_dict(),
            "actors": self.actors.state_dict(),
            "critics": self.critics.state_dict(),
            "policy_optimizer": self.policy_optimizer.state_dict() if self.uses_ppo else None,
            "bc_optimizer": self.bc_optimizer.state_dict() if self.clones_behaviour else None,
            "sample_generator": self.sample_generator.get_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.normalizers.load_state_dict(state["normalizers"])
        self.actors.load_state_dict(state["actors"])
        self.critics.load_state_dict(state["critics"])
        if self.uses_ppo:
            self.policy_optimizer.load_state_dict(state["policy_optimizer"])
        if self.clones_behaviour:
            self.bc_optimizer.load_state_dict(state["bc_optimizer"])
        self.sample_generator.set_state(state["sample_generator"])
