"""Network builders: per-group actor, critic (torchrl MultiAgentMLP, decentralised) and observation scaling.

IPPO as in the paper's Methodology: each agent's actor and critic see only its own observation
(``centralized=False``). One :class:`ObservationNormalizer` per group, fitted on the demonstrations,
is shared by the actor, the critic and the group's discriminator, so all three see the same inputs.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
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


class NormalizedDiscriminator(nn.Module):
    """A discriminator on [obs, one-hot action] whose observation part goes through the shared normalizer."""

    def __init__(self, normalizer: ObservationNormalizer, body: nn.Module) -> None:
        super().__init__()
        self.normalizer, self.body = normalizer, body
        self.obs_dim = int(normalizer.mean.shape[0])

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        obs, act = features[..., : self.obs_dim], features[..., self.obs_dim :]
        return self.body(torch.cat([self.normalizer(obs), act], dim=-1))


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


def make_actor(
    group: str,
    obs_dim: int,
    n_agents: int,
    n_actions: int,
    normalizer: ObservationNormalizer,
    hidden: Sequence[int],
    share: bool,
    action_spec,
    device="cpu",
) -> ProbabilisticActor:
    """Categorical policy over the rudder actions; writes (group, action) and (group, action_log_prob)."""
    net = nn.Sequential(normalizer, _mlp(obs_dim, n_actions, n_agents, hidden, share, device))
    module = TensorDictModule(net, in_keys=[(group, "observation")], out_keys=[(group, "logits")])
    return ProbabilisticActor(
        module=module,
        spec=action_spec,
        in_keys=[(group, "logits")],
        out_keys=[(group, "action")],
        distribution_class=torch.distributions.Categorical,
        return_log_prob=True,
        log_prob_key=(group, "action_log_prob"),
    )


def make_critic(
    group: str,
    obs_dim: int,
    n_agents: int,
    normalizer: ObservationNormalizer,
    hidden: Sequence[int],
    share: bool,
    device="cpu",
) -> TensorDictModule:
    """State value from the agent's own observation (decentralised critic: IPPO)."""
    net = nn.Sequential(normalizer, _mlp(obs_dim, 1, n_agents, hidden, share, device))
    return TensorDictModule(net, in_keys=[(group, "observation")], out_keys=[(group, "state_value")])


def make_policy(actors: dict[str, ProbabilisticActor]) -> TensorDictSequential:
    """All groups' actors in one module, as the collector needs."""
    return TensorDictSequential(*actors.values())
