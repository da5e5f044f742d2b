"""The GAIL discriminator objective of one agent group, and the learning reward it hands to IPPO.

torchrl's ``GAILLoss`` cannot be used here: it indexes flat keys only (our batches carry
``("agent", group, ...)`` nested keys with a ``[B, T, n_agents]`` batch shape) and its gradient penalty
interpolates and differentiates the raw action tensor, which fails on integer actions. This module
one-hot encodes the discrete actions once, so the discriminator, the penalty and the reward all see the
same float input ``cat([observation, one_hot(action)], -1)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torch import nn
from torchrl.objectives import LossModule


def make_discriminator(
    obs_dim: int,
    n_actions: int,
    hidden: Sequence[int] = (64, 64),
    activation: type[nn.Module] = nn.Tanh,
    *,
    spectral_norm: bool = False,
) -> nn.Module:
    """A plain MLP ``[..., obs_dim + n_actions] -> [..., 1]`` logit.

    ``spectral_norm`` bounds each layer's Lipschitz constant, an alternative to the gradient penalty that
    keeps the discriminator from saturating (and the reward from exploding) when it wins too easily.
    """
    for name, value in (("obs_dim", obs_dim), ("n_actions", n_actions)):
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"make_discriminator: {name} must be a positive int, got {value!r}")
    hidden = tuple(hidden)
    if any(not isinstance(h, int) or h < 1 for h in hidden):
        raise ValueError(f"make_discriminator: hidden must hold positive ints, got {hidden!r}")
    sizes = (obs_dim + n_actions, *hidden, 1)
    layers: list[nn.Module] = []
    for i, (fan_in, fan_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        linear = nn.Linear(fan_in, fan_out)
        layers.append(nn.utils.parametrizations.spectral_norm(linear) if spectral_norm else linear)
        if i < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)


def _as_tuple(key: NestedKey) -> tuple[str, ...]:
    return (key,) if isinstance(key, str) else tuple(key)


class GAILDiscriminatorLoss(LossModule):
    """Binary cross-entropy discriminator loss of one agent group, with optional gradient penalty.

    Label convention: expert pairs are labelled 1 and agent pairs 0, so ``D = sigmoid(logit)`` is the
    probability that a pair is the expert's. The loss is ``BCE(D_expert, 1).mean() + BCE(D_agent, 0).mean()``
    (each side averaged on its own, so unequal batch sizes weigh the two classes equally).

    The paper's Eq. for the discriminator loss, ``E_agent[log D] + E_expert[log(1 - D)]``, is written with the
    opposite convention (Ho & Ermon's: D = probability that the pair is the agent's). Substituting D -> 1 - D
    turns it into ours; we use the expert convention because it is the one under which the paper's reward
    ``r = -log(1 - D)`` grows as a pair looks more expert-like (see :meth:`reward`).

    Input keys (``group`` fixed at construction; prefixes settable with ``set_keys(agent=..., expert=...)``):
    ``("agent", group, "observation")``, ``("agent", group, "action")``,
    ``("expert", group, "observation")``, ``("expert", group, "action")``. Observations are float
    ``[..., obs_dim]``; actions are integer indices of shape ``[...]`` or ``[..., 1]`` (or already one-hot
    floats ``[..., n_actions]``). Any leading batch shape is flattened, and agent and expert batches may
    differ in size. Inputs are detached: only the discriminator's parameters receive gradients.
    """

    @dataclass
    class _AcceptedKeys:
        """Key prefixes; the full key is ``(*prefix, group, observation | action)``."""

        agent: NestedKey = "agent"
        expert: NestedKey = "expert"
        observation: str = "observation"
        action: str = "action"

    default_keys = _AcceptedKeys
    out_keys = [
        "loss_discriminator",
        "loss_gradient_penalty",
        "accuracy_expert",
        "accuracy_agent",
        "d_expert",
        "d_agent",
    ]

    def __init__(
        self,
        discriminator: nn.Module,
        *,
        group: str,
        n_actions: int,
        gradient_penalty: float = 0.0,
    ) -> None:
        if not isinstance(discriminator, nn.Module):
            raise TypeError(
                f"GAILDiscriminatorLoss: discriminator must be an nn.Module, got {type(discriminator)}"
            )
        if not isinstance(group, str) or not group:
            raise ValueError(f"GAILDiscriminatorLoss: group must be a non-empty str, got {group!r}")
        if not isinstance(n_actions, int) or n_actions < 1:
            raise ValueError(f"GAILDiscriminatorLoss: n_actions must be a positive int, got {n_actions!r}")
        if not math.isfinite(gradient_penalty) or gradient_penalty < 0:
            raise ValueError(
                "GAILDiscriminatorLoss: gradient_penalty must be a finite float >= 0, "
                f"got {gradient_penalty!r}"
            )
        super().__init__()
        self.discriminator = discriminator
        self.group = group
        self.n_actions = n_actions
        self.gradient_penalty = float(gradient_penalty)

    @property
    def functional(self) -> bool:
        """The discriminator is held as a stateful module (no functional parameter copies)."""
        return False

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        """No value estimator: nothing to forward."""

    def _key(self, prefix: NestedKey, field: str) -> tuple[str, ...]:
        return (*_as_tuple(prefix), self.group, field)

    @property
    def in_keys(self) -> list[tuple[str, ...]]:
        keys = self.tensor_keys
        return [self._key(p, f) for p in (keys.agent, keys.expert) for f in (keys.observation, keys.action)]

    def _param_dtype(self) -> torch.dtype:
        param = next(self.discriminator.parameters(), None)
        return param.dtype if param is not None else torch.get_default_dtype()

    def features(
        self, observation: torch.Tensor, action: torch.Tensor, *, name: str = "input"
    ) -> torch.Tensor:
        """``cat([observation, one_hot(action)], -1)``, detached, in the discriminator's dtype.

        Leading dims are kept; ``name`` says which input a validation error is about.
        """
        if not torch.is_floating_point(observation) or observation.ndim < 1:
            raise ValueError(
                f"{name} observation must be a float tensor [..., obs_dim], got dtype {observation.dtype} "
                f"shape {tuple(observation.shape)}"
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
        dtype = self._param_dtype()
        return torch.cat([observation.to(dtype), one_hot.to(dtype)], dim=-1).detach()

    def _flat_inputs(self, td: TensorDictBase, prefix: NestedKey) -> torch.Tensor:
        keys = []
        for field in (self.tensor_keys.observation, self.tensor_keys.action):
            key = self._key(prefix, field)
            if key not in td.keys(include_nested=True):
                present = sorted(
                    ".".join(_as_tuple(k)) for k in td.keys(include_nested=True, leaves_only=True)
                )
                raise KeyError(
                    f"GAILDiscriminatorLoss: input key {'.'.join(key)} is missing; "
                    f"present keys: {', '.join(present)}"
                )
            keys.append(key)
        x = self.features(td.get(keys[0]), td.get(keys[1]), name=str(_as_tuple(prefix)[0]))
        x = x.reshape(-1, x.shape[-1])
        if x.shape[0] == 0:
            raise ValueError(
                f"GAILDiscriminatorLoss: the {_as_tuple(prefix)[0]} batch of {self.group!r} is empty"
            )
        return x

    def _penalty(self, expert: torch.Tensor, agent: torch.Tensor) -> torch.Tensor:
        """WGAN-GP term: (||grad_x logit(x)|| - 1)^2 on random points between random expert/agent pairs."""
        n = min(expert.shape[0], agent.shape[0])
        device = expert.device
        pick_e = torch.randperm(expert.shape[0], device=device)[:n]
        pick_a = torch.randperm(agent.shape[0], device=device)[:n]
        alpha = torch.rand(n, 1, device=device, dtype=expert.dtype)
        with torch.enable_grad():
            mix = (alpha * expert[pick_e] + (1 - alpha) * agent[pick_a]).requires_grad_(True)
            (grad,) = torch.autograd.grad(self.discriminator(mix).sum(), mix, create_graph=True)
        return self.gradient_penalty * ((grad.norm(dim=-1) - 1) ** 2).mean()

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Losses ``loss_discriminator`` and ``loss_gradient_penalty`` plus detached diagnostics.

        Diagnostics: ``accuracy_expert`` is the share of expert pairs with D > 0.5, ``accuracy_agent`` the
        share of agent pairs with D < 0.5, ``d_expert`` / ``d_agent`` the mean D on each side.
        """
        expert = self._flat_inputs(tensordict, self.tensor_keys.expert)
        agent = self._flat_inputs(tensordict, self.tensor_keys.agent)
        n_e = expert.shape[0]
        logits = self.discriminator(torch.cat([expert, agent], dim=0))
        if logits.shape != (n_e + agent.shape[0], 1):
            raise ValueError(
                "GAILDiscriminatorLoss: the discriminator must map [N, D] to [N, 1] logits, "
                f"got {tuple(logits.shape)}"
            )
        logit_e, logit_a = logits[:n_e], logits[n_e:]
        loss = F.binary_cross_entropy_with_logits(
            logit_e, torch.ones_like(logit_e)
        ) + F.binary_cross_entropy_with_logits(logit_a, torch.zeros_like(logit_a))
        if self.gradient_penalty > 0:
            penalty = self._penalty(expert, agent)
        else:
            penalty = torch.zeros((), device=loss.device, dtype=loss.dtype)
        with torch.no_grad():
            out = {
                "accuracy_expert": (logit_e > 0).to(loss.dtype).mean(),
                "accuracy_agent": (logit_a < 0).to(loss.dtype).mean(),
                "d_expert": torch.sigmoid(logit_e).mean(),
                "d_agent": torch.sigmoid(logit_a).mean(),
            }
        return TensorDict(
            {"loss_discriminator": loss, "loss_gradient_penalty": penalty, **out}, batch_size=[]
        )

    @torch.no_grad()
    def reward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Learning reward ``r = -log(1 - D(o, a)) = softplus(logit)``, shape ``[..., 1]``.

        With D = sigmoid(logit), 1 - D = sigmoid(-logit), so -log(1 - D) = softplus(logit): the stable form
        never takes the log of a saturated probability. It is >= 0 and rises as the pair looks expert-like.
        """
        x = self.features(observation, action, name="reward")
        lead = x.shape[:-1]
        logits = self.discriminator(x.reshape(-1, x.shape[-1]))
        return F.softplus(logits).reshape(*lead, 1)
