"""Network builders: per-group actor, critic (torchrl MultiAgentMLP, decentralised), discriminator and
observation scaling.

IPPO as in the paper's Methodology: each agent's actor and critic see only its own observation
(``centralized=False``). One :class:`ObservationNormalizer` per group, fitted on the demonstrations,
is shared by the actor, the critic and the group's discriminator, so all three see the same inputs.
:class:`ActorCriticFactory` is the one place that builds actors and critics, for training and evaluation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import torch
import torch.nn.functional as F
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.modules import MultiAgentMLP, ProbabilisticActor


class ObservationNormalizer(nn.Module):
    """Affine scaling (x - mean) / std with statistics fitted once, saved in the module's buffers."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    @torch.no_grad()
    def fit(self, observations: torch.Tensor, min_std: float = 0.1) -> None:
        flat = observations.reshape(-1, observations.shape[-1]).float()
        self.mean.copy_(flat.mean(0))
        self.std.copy_(flat.std(0).clamp(min=min_std))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return (obs - self.mean) / self.std


# --- discriminator -----------------------------------------------------------------------------------------
class GroupDiscriminator(nn.Module):
    """``D_g(o, a)`` as a logit: normalises the observation and one-hot encodes the discrete action itself.

    Two stages, because the gradient penalty needs the space in between: :meth:`features` is the raw
    ``cat([observation, one_hot(action)], -1)`` (validated, detached, in the body's dtype) and :meth:`head`
    maps such features to a logit (the normaliser applied to the observation part, then the MLP body).
    ``forward(observation, action)`` is ``head(features(...))`` with any leading batch shape kept.
    """

    def __init__(self, normalizer: ObservationNormalizer, n_actions: int, body: nn.Module) -> None:
        super().__init__()
        self.normalizer, self.body = normalizer, body
        self.obs_dim = int(normalizer.mean.shape[0])
        self.n_actions = n_actions

    def _dtype(self) -> torch.dtype:
        param = next(self.body.parameters(), None)
        return param.dtype if param is not None else torch.get_default_dtype()

    def features(
        self, observation: torch.Tensor, action: torch.Tensor, *, name: str = "discriminator"
    ) -> torch.Tensor:
        """``cat([observation, one_hot(action)], -1)`` with leading dims kept; ``name`` titles the errors.

        Actions are integer indices ``[...]`` / ``[..., 1]`` or one-hot floats ``[..., n_actions]``.
        """
        if not torch.is_floating_point(observation) or observation.shape[-1:] != (self.obs_dim,):
            raise ValueError(
                f"{name} observation must be a float tensor [..., {self.obs_dim}], got dtype "
                f"{observation.dtype} shape {tuple(observation.shape)}"
            )
        lead = observation.shape[:-1]
        if torch.is_floating_point(action):
            if action.shape != (*lead, self.n_actions):
                raise ValueError(
                    f"{name} action: a float action must be one-hot of shape {(*lead, self.n_actions)}, "
                    f"got {tuple(action.shape)}"
                )
            one_hot = action
        else:
            if action.shape == (*lead, 1):
                action = action.squeeze(-1)
            if action.shape != lead:
                raise ValueError(
                    f"{name} action: integer actions must have shape {tuple(lead)} or {(*lead, 1)} to match "
                    f"the observation {tuple(observation.shape)}, got {tuple(action.shape)}"
                )
            if action.numel() and (int(action.min()) < 0 or int(action.max()) >= self.n_actions):
                raise ValueError(
                    f"{name} action: values must lie in [0, {self.n_actions}), got "
                    f"[{int(action.min())}, {int(action.max())}]"
                )
            one_hot = F.one_hot(action.long(), self.n_actions)
        dtype = self._dtype()
        return torch.cat([observation.to(dtype), one_hot.to(dtype)], dim=-1).detach()

    def head(self, features: torch.Tensor) -> torch.Tensor:
        """``[N, obs_dim + n_actions]`` raw features -> ``[N, 1]`` logits."""
        obs, act = features[..., : self.obs_dim], features[..., self.obs_dim :]
        return self.body(torch.cat([self.normalizer(obs), act], dim=-1))

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        x = self.features(observation, action)
        return self.head(x.reshape(-1, x.shape[-1])).reshape(*x.shape[:-1], 1)


def make_discriminator(
    *,
    group: str,
    obs_dim: int,
    n_actions: int,
    normalizer: ObservationNormalizer | None = None,
    hidden: Sequence[int] = (64, 64),
    activation: type[nn.Module] = nn.Tanh,
    spectral_norm: bool = False,
) -> TensorDictModule:
    """The group's discriminator: in_keys ``(group, "observation"), (group, "action")``, out key
    ``(group, "logit")``. ``normalizer`` defaults to the identity scaling (mean 0, std 1).

    ``spectral_norm`` bounds each layer's Lipschitz constant, an alternative to the gradient penalty that
    keeps the discriminator from saturating (and the reward from exploding) when it wins too easily.
    """
    if not isinstance(group, str) or not group:
        raise ValueError(f"make_discriminator: group must be a non-empty str, got {group!r}")
    for name, value in (("obs_dim", obs_dim), ("n_actions", n_actions)):
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"make_discriminator: {name} must be a positive int, got {value!r}")
    hidden = tuple(hidden)
    if any(not isinstance(h, int) or h < 1 for h in hidden):
        raise ValueError(f"make_discriminator: hidden must hold positive ints, got {hidden!r}")
    if normalizer is not None and normalizer.mean.shape != (obs_dim,):
        raise ValueError(
            f"make_discriminator: normalizer dim {tuple(normalizer.mean.shape)} != obs_dim {obs_dim}"
        )
    sizes = (obs_dim + n_actions, *hidden, 1)
    layers: list[nn.Module] = []
    for i, (fan_in, fan_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        linear = nn.Linear(fan_in, fan_out)
        layers.append(nn.utils.parametrizations.spectral_norm(linear) if spectral_norm else linear)
        if i < len(sizes) - 2:
            layers.append(activation())
    net = GroupDiscriminator(normalizer or ObservationNormalizer(obs_dim), n_actions, nn.Sequential(*layers))
    return TensorDictModule(
        net, in_keys=[(group, "observation"), (group, "action")], out_keys=[(group, "logit")]
    )


# --- actor and critic --------------------------------------------------------------------------------------
def _mlp(
    obs_dim: int, out_dim: int, n_agents: int, hidden: Sequence[int], share: bool, device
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
        activation_class=nn.Tanh,
    )


@dataclass(frozen=True)
class ActorCriticFactory:
    """Builds a group's actor and critic from the env's specs: one recipe for training and evaluation.

    ``share_followers`` shares one network among a group's agents (MultiAgentMLP ``share_params``).
    """

    hidden: tuple[int, ...]
    share_followers: bool
    device: torch.device | str = "cpu"

    @classmethod
    def from_config(cls, model: Mapping[str, Any], device: torch.device | str = "cpu") -> ActorCriticFactory:
        """From the ``model`` config section (a DictConfig or a checkpoint's plain dict)."""
        hidden = tuple(int(h) for h in model["hidden"])
        if not hidden or any(h < 1 for h in hidden):
            raise ValueError(f"model.hidden must be a non-empty list of positive ints, got {list(hidden)}")
        return cls(hidden=hidden, share_followers=bool(model["share_followers"]), device=device)

    def _net(self, env, group: str, normalizer: ObservationNormalizer, out_dim: int) -> nn.Sequential:
        obs_dim = env.observation_spec[group, "observation"].shape[-1]
        n_agents = len(env.group_map[group])
        mlp = _mlp(obs_dim, out_dim, n_agents, self.hidden, self.share_followers, self.device)
        return nn.Sequential(normalizer, mlp)

    def actor(self, env, group: str, normalizer: ObservationNormalizer) -> ProbabilisticActor:
        """Categorical policy over the rudder actions; writes (group, action) and (group, action_log_prob)."""
        net = self._net(env, group, normalizer, env.n_actions)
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
        net = self._net(env, group, normalizer, 1)
        return TensorDictModule(net, in_keys=[(group, "observation")], out_keys=[(group, "state_value")])


def make_policy(actors: dict[str, ProbabilisticActor]) -> TensorDictSequential:
    """All groups' actors in one module, as the collector needs."""
    return TensorDictSequential(*actors.values())
