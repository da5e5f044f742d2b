"""Network builders: observation scaling, seed-stacked MLPs, per-group actor and critic (torchrl
MultiAgentMLP, decentralised) and the seeded rollout policy.

IPPO as in the paper's Methodology: each agent's actor and critic see only its own observation
(``centralized=False``). One :class:`ObservationNormalizer` per group, fitted on the demonstrations,
is shared by the actor, the critic and the group's discriminator (:mod:`magaisil.discriminator`), so all
three see the same inputs. :class:`ActorCriticFactory` is the one place that builds actors and critics,
for training and evaluation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import torch
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import nn
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import MultiAgentMLP, ProbabilisticActor

from magaisil.seeding import ALIGNMENT, aligned_input, aligned_output, derived_seed, seeds_in_scope


class ObservationNormalizer(nn.Module):
    """Affine scaling (x - mean) / std, one set of statistics per seed, fitted once, saved as buffers.

    Buffers are seed-major ``[S, dim]``; inputs are seed-major too (first dimension ``S * X``), so seed
    ``k``'s rows are scaled with seed ``k``'s demonstrations' statistics (:mod:`magaisil.seeding`).
    """

    def __init__(self, dim: int, n_seeds: int = 1) -> None:
        super().__init__()
        self.n_seeds = n_seeds
        self.register_buffer("mean", torch.zeros(n_seeds, dim))
        self.register_buffer("std", torch.ones(n_seeds, dim))

    @property
    def dim(self) -> int:
        return int(self.mean.shape[-1])

    @torch.no_grad()
    def fit(self, observations: torch.Tensor, index: int, min_std: float = 0.1) -> None:
        """Fit the statistics of the seed at ``index`` in the stack on its demonstrations' observations."""
        flat = observations.reshape(-1, observations.shape[-1]).float()
        self.mean[index].copy_(flat.mean(0))
        self.std[index].copy_(flat.std(0).clamp(min=min_std))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        seeds = seeds_in_scope(self.n_seeds)  # all, or those of an only_seeds scope
        x = obs.reshape(len(seeds), -1, obs.shape[-1])
        return ((x - self.mean[seeds, None]) / self.std[seeds, None]).reshape(obs.shape)


class SeedMLP(nn.Module):
    """An MLP per seed (and per agent, unless shared), all evaluated by one vmapped ``MultiAgentMLP`` call.

    Input ``[S * X, ..., n_agents, in_dim]`` (seed-major), output ``[S * X, ..., n_agents, out_dim]``. The
    ``S * units`` networks are the stacked parameters of a single ``MultiAgentMLP(share_params=False)``;
    seed ``k``'s are initialised from :func:`~magaisil.seeding.derived_seed` ``(seed_k, name)``, so they
    are the same whether the seed trains alone or in a batch of any size.

    ``exact`` (the default): each seed's network is evaluated on its own, with the very calls a solo run
    makes (one ``addmm`` per layer and unit on fresh aligned operands), so seed ``k`` of a batch computes
    bitwise what it computes alone; :func:`~magaisil.seeding.only_seeds` narrows it to some seeds. Otherwise
    all seeds go through one vmapped ``MultiAgentMLP`` call (batched ``bmm``: faster, but a seed's rounding
    then depends on the batch, see :mod:`magaisil.seeding`).
    """

    def __init__(
        self,
        in_dim: int,
        out_dim: int,
        n_agents: int,
        hidden: Sequence[int],
        *,
        seeds: Sequence[int],
        name: str,
        share: bool,
        normalizer: ObservationNormalizer | None = None,
        activation: type[nn.Module] = nn.Tanh,
        device: torch.device | str = "cpu",
        exact: bool = True,
    ) -> None:
        super().__init__()
        self.exact = bool(exact)
        if normalizer is not None and normalizer.n_seeds != len(seeds):
            raise ValueError(
                f"SeedMLP {name}: normalizer has {normalizer.n_seeds} seeds, expected {len(seeds)}"
            )
        self.n_seeds, self.n_agents, self.share = len(seeds), n_agents, share
        self.units = 1 if share else n_agents
        self.normalizer = normalizer
        with torch.random.fork_rng(devices=[]):  # no global randomness consumed
            self.mlp = _mlp(in_dim, out_dim, self.n_seeds * self.units, hidden, False, device, activation)
            with torch.no_grad():
                for k, seed in enumerate(seeds):
                    torch.manual_seed(derived_seed(seed, name))
                    own = _mlp(in_dim, out_dim, self.units, hidden, False, "cpu", activation)
                    self.mlp.params.data[k * self.units : (k + 1) * self.units].update_(own.params.data)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.normalizer is not None:
            x = self.normalizer(x)
        seeds = seeds_in_scope(self.n_seeds)
        if self.exact or len(seeds) != self.n_seeds:
            return self._per_seed(x, seeds)
        s, n, d = self.n_seeds, x.shape[-2], x.shape[-1]
        lead = x.shape[:-2]
        x = x.reshape(s, -1, n, d)
        m = x.shape[1]
        if self.share:  # [S, M, n, d] -> [M, n, S, d]: the seed is the MultiAgentMLP's agent axis
            y = self.mlp(x.permute(1, 2, 0, 3)).permute(2, 0, 1, 3)
        else:  # [S, M, n, d] -> [M, S * n, d]
            y = self.mlp(x.transpose(0, 1).reshape(m, s * n, d)).reshape(m, s, n, -1).transpose(0, 1)
        return y.reshape(*lead, n, y.shape[-1])

    def _per_seed(self, x: torch.Tensor, seeds: list[int]) -> torch.Tensor:
        """Each seed's rows through its own network, as a solo run computes them (the exact path)."""
        n, d = x.shape[-2], x.shape[-1]
        lead = x.shape[:-2]
        rows = x.reshape(len(seeds), -1, n, d)
        # The template network's layers, each Linear as its stacked weights transposed and split per unit
        # (one transpose and one unbind per call, not one per seed; the backward stacks the units' gradients
        # once instead of adding one full-size tensor per unit).
        layers = [
            (
                self.mlp.params[name, "weight"].transpose(-1, -2).unbind(0),
                self.mlp.params[name, "bias"].unbind(0),
            )
            if isinstance(module, nn.Linear)
            else module
            for name, module in self.mlp._empty_net.named_children()
        ]
        outs = []
        for i, k in enumerate(seeds):
            if self.share:  # the agents' rows of the seed through its one network
                y = self._layers(layers, k, rows[i].reshape(-1, d)).reshape(rows.shape[1], n, -1)
            else:
                u = self.units
                y = torch.stack([self._layers(layers, k * u + a, rows[i, :, a]) for a in range(n)], 1)
            outs.append(aligned_output(y))
        y = outs[0] if len(outs) == 1 else torch.cat(outs)
        return y.reshape(*lead, n, y.shape[-1])

    @staticmethod
    def _layers(layers: list, unit: int, h: torch.Tensor) -> torch.Tensor:
        """Network ``unit`` of the stack on ``[rows, in_dim]``: per Linear the ``addmm(bias, h, weight.t())``
        that ``F.linear`` makes, on aligned operands, and the activations."""
        h = aligned_input(h)
        for layer in layers:
            if isinstance(layer, nn.Module):
                h = layer(h)
                continue
            w_t = layer[0][unit]  # [in, out]: the unit's weight, transposed (a view, as F.linear's)
            if w_t.data_ptr() % ALIGNMENT:
                w_t = w_t.t().clone().t()
            h = torch.addmm(layer[1][unit], h, w_t)
        return h


# --- actor and critic --------------------------------------------------------------------------------------
def _mlp(
    obs_dim: int,
    out_dim: int,
    n_agents: int,
    hidden: Sequence[int],
    share: bool,
    device,
    activation: type[nn.Module] = nn.Tanh,
) -> MultiAgentMLP:
    return MultiAgentMLP(
        n_agent_inputs=obs_dim,
        n_agent_outputs=out_dim,
        n_agents=n_agents,
        centralized=False,
        share_params=share,
        device=device,
        depth=len(hidden),
        num_cells=list(hidden),
        activation_class=activation,
    )


@dataclass(frozen=True)
class ActorCriticFactory:
    """Builds a group's actor and critic from the env's specs: one recipe for training and evaluation.

    ``share_followers`` shares one network among a group's agents (within a seed); ``seeds`` stacks one
    set of networks per seed (:class:`SeedMLP`, ``exact`` or vmapped).
    """

    hidden: tuple[int, ...]
    share_followers: bool
    device: torch.device | str = "cpu"
    seeds: tuple[int, ...] = (0,)
    exact: bool = True

    @classmethod
    def from_config(
        cls,
        model: Mapping[str, Any],
        device: torch.device | str = "cpu",
        seeds: Sequence[int] = (0,),
        exact: bool = True,
    ) -> ActorCriticFactory:
        """From the ``model`` config section (a DictConfig or a checkpoint's plain dict)."""
        hidden = tuple(int(h) for h in model["hidden"])
        if not hidden or any(h < 1 for h in hidden):
            raise ValueError(f"model.hidden must be a non-empty list of positive ints, got {list(hidden)}")
        return cls(
            hidden=hidden,
            share_followers=bool(model["share_followers"]),
            device=device,
            seeds=tuple(int(s) for s in seeds),
            exact=bool(exact),
        )

    def logits_net(
        self, env, group: str, normalizer: ObservationNormalizer, out_dim: int, name: str
    ) -> SeedMLP:
        obs_dim = env.observation_spec[group, "observation"].shape[-1]
        n_agents = len(env.group_map[group])
        return SeedMLP(
            obs_dim,
            out_dim,
            n_agents,
            self.hidden,
            seeds=self.seeds,
            name=f"{name}/{group}",
            share=self.share_followers,
            normalizer=normalizer,
            device=self.device,
            exact=self.exact,
        )

    def actor(self, env, group: str, normalizer: ObservationNormalizer) -> ProbabilisticActor:
        """Categorical policy over the rudder actions; writes (group, action) and (group, action_log_prob).

        It samples from the global generator: training rollouts go through :func:`make_seeded_policy`
        instead, whose draws are per seed; this one serves the losses (``get_dist``) and evaluation."""
        net = self.logits_net(env, group, normalizer, env.n_actions, "actor")
        module = TensorDictModule(net, in_keys=[(group, "observation")], out_keys=[(group, "logits")])
        return ProbabilisticActor(
            module=module,
            spec=env.full_action_spec[group, "action"],
            in_keys=[(group, "logits")],
            out_keys=[(group, "action")],
            distribution_class=torch.distributions.Categorical,
            return_log_prob=True,
            log_prob_key=(group, "action_log_prob"),
        )

    def critic(self, env, group: str, normalizer: ObservationNormalizer) -> TensorDictModule:
        """State value from the agent's own observation (decentralised critic: IPPO)."""
        net = self.logits_net(env, group, normalizer, 1, "critic")
        return TensorDictModule(net, in_keys=[(group, "observation")], out_keys=[(group, "state_value")])


def make_policy(actors: dict[str, ProbabilisticActor]) -> TensorDictSequential:
    """All groups' actors in one module (evaluation)."""
    return TensorDictSequential(*actors.values())


class SeededCategorical(TensorDictModuleBase):
    """Samples a group's actions from its logits with one generator per seed (Gumbel-max), so that each seed
    of a batch draws exactly what it would draw alone, under ``ExplorationType.RANDOM`` (what the collector
    sets); greedy (argmax) otherwise, as torchrl's ``ProbabilisticActor`` is by default. Writes
    ``(group, "action")`` and ``(group, "action_log_prob")``."""

    def __init__(self, group: str, generators: Sequence[torch.Generator]) -> None:
        super().__init__()
        self.in_keys = [(group, "logits")]
        self.out_keys = [(group, "action"), (group, "action_log_prob")]
        self.generators = list(generators)

    def forward(self, tensordict):
        logits = tensordict.get(self.in_keys[0])
        s, a = len(self.generators), logits.shape[-1]
        flat = logits.reshape(s, -1, a)
        if exploration_type() != ExplorationType.RANDOM:
            action = flat.argmax(-1)
        else:
            rows = flat.shape[1]
            u = torch.stack(
                [
                    torch.rand(rows, a, generator=g, device=logits.device, dtype=logits.dtype)
                    for g in self.generators
                ]
            )
            action = (flat - torch.log(-torch.log(u))).argmax(-1)
        log_prob = torch.log_softmax(flat, -1).gather(-1, action[..., None])[..., 0]
        tensordict.set(self.out_keys[0], action.reshape(logits.shape[:-1]))
        tensordict.set(self.out_keys[1], log_prob.reshape(logits.shape[:-1]))
        return tensordict


def make_seeded_policy(
    actors: dict[str, ProbabilisticActor], generators: Sequence[torch.Generator]
) -> TensorDictSequential:
    """The rollout policy: each group's logits module, then :class:`SeededCategorical` on its own draws."""
    modules = []
    for group, actor in actors.items():
        modules += [actor[0], SeededCategorical(group, generators)]
    return TensorDictSequential(*modules)
