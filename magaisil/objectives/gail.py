"""The GAIL discriminator objective of one agent group, and the learning reward it hands to IPPO.

torchrl's ``GAILLoss`` cannot be used here: our batches carry ``("agent", group, ...)`` nested keys with a
``[B, T, n_agents]`` batch shape, and its gradient penalty interpolates and differentiates the raw action
tensor, which fails on integer actions. The discriminator (:func:`magaisil.discriminator.make_discriminator`)
normalises and one-hot encodes its inputs itself; the penalty interpolates in its feature space
``cat([observation, one_hot(action)], -1)``, where interpolation is defined.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule


def _name(key: NestedKey) -> str:
    return key if isinstance(key, str) else ".".join(key)


def _softplus(x: torch.Tensor) -> torch.Tensor:
    """``log(1 + e^x)`` in the stable form ``max(x, 0) + log1p(e^-|x|)``: torch's ``softplus`` and
    ``sigmoid`` round a tensor's vectorised body and its scalar tail differently, so a seed's value would
    depend on where its rows sit in a seed batch; ``exp``, ``log1p`` and ``relu`` do not
    (:mod:`magaisil.seeding`)."""
    return torch.relu(x) + torch.log1p(torch.exp(-x.abs()))


def _sigmoid(x: torch.Tensor) -> torch.Tensor:
    """``1 / (1 + e^-x)``, for the reason of :func:`_softplus`."""
    return 1 / (1 + torch.exp(-x))


class GAILDiscriminatorLoss(LossModule):
    """Binary cross-entropy discriminator loss of one agent group, with optional gradient penalty.

    Label convention (``logits_expert_is_high``): expert pairs are labelled 1 and agent pairs 0, so
    ``D = sigmoid(logit)`` is the probability that a pair is the expert's. The loss is
    ``BCE(D_expert, 1).mean() + BCE(D_agent, 0).mean()`` (each side averaged on its own, so unequal batch
    sizes weigh the two classes equally), per seed of a seed-stacked discriminator: the losses are ``[S]``,
    never reduced across seeds (sum them to optimise: each seed's slice then gets its own gradient).

    The paper's Eq. for the discriminator loss, ``E_agent[log D] + E_expert[log(1 - D)]``, is written with the
    opposite convention (Ho & Ermon's: D = probability that the pair is the agent's). Substituting D -> 1 - D
    turns it into ours; we use the expert convention because it is the one under which the paper's reward
    ``r = -log(1 - D)`` (Eq. 5) grows as a pair looks more expert-like (see :meth:`reward`).

    Args:
        discriminator: a ``TensorDictModule`` with in_keys ``[observation, action]`` and one logit out key,
            whose module offers ``features(observation, action, name=)`` and ``head(features)``
            (:class:`magaisil.discriminator.GroupDiscriminator`): the penalty interpolates between features.
        gradient_penalty: weight of the WGAN-GP term; 0 switches it off.

    Keys (``set_keys``): ``agent_observation``, ``agent_action``, ``expert_observation``, ``expert_action``
    are what :meth:`forward` reads; ``observation``, ``action`` what :meth:`reward` reads and ``reward`` what
    it writes. For a group ``g`` of a multi-agent batch, set them to ``("agent", g, "observation")``, ...,
    ``(g, "observation")``, ``(g, "action")`` and ``("next", g, "reward")``. Observations are float
    ``[..., obs_dim]``; actions integer indices ``[...]`` / ``[..., 1]`` or one-hot floats. Any leading
    batch shape is flattened in :meth:`forward`, and agent and expert batches may differ in size. Inputs are
    detached: only the discriminator's parameters receive gradients.
    """

    @dataclass
    class _AcceptedKeys:
        """The tensordict keys this loss reads and writes (full nested keys)."""

        agent_observation: NestedKey = ("agent", "observation")
        agent_action: NestedKey = ("agent", "action")
        expert_observation: NestedKey = ("expert", "observation")
        expert_action: NestedKey = ("expert", "action")
        observation: NestedKey = "observation"
        action: NestedKey = "action"
        reward: NestedKey = ("next", "reward")

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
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
        discriminator: TensorDictModuleBase,
        *,
        gradient_penalty: float = 0.0,
        generators: Sequence[torch.Generator] | None = None,
    ) -> None:
        if not isinstance(discriminator, TensorDictModuleBase):
            raise TypeError(
                f"GAILDiscriminatorLoss: discriminator must be a TensorDictModule, got {type(discriminator)}"
            )
        if len(discriminator.in_keys) != 2 or len(discriminator.out_keys) != 1:
            raise ValueError(
                "GAILDiscriminatorLoss: discriminator needs in_keys [observation, action] and one out key, "
                f"got in_keys {discriminator.in_keys} out_keys {discriminator.out_keys}"
            )
        net = getattr(discriminator, "module", None)
        if not (callable(getattr(net, "features", None)) and callable(getattr(net, "head", None))):
            raise TypeError(
                "GAILDiscriminatorLoss: discriminator.module must offer features() and head() "
                "(see magaisil.discriminator.GroupDiscriminator)"
            )
        if not math.isfinite(gradient_penalty) or gradient_penalty < 0:
            raise ValueError(
                "GAILDiscriminatorLoss: gradient_penalty must be a finite float >= 0, "
                f"got {gradient_penalty!r}"
            )
        super().__init__()
        self.discriminator = discriminator
        self.gradient_penalty = float(gradient_penalty)
        # The penalty's random pairs: each seed's own stream (the algorithm passes its seeds' sample
        # generators, in the stack's order); None: the global RNG.
        self.generators: list[torch.Generator] | None = None if generators is None else list(generators)

    @property
    def functional(self) -> bool:
        """The discriminator is held as a stateful module (no functional parameter copies)."""
        return False

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        """No value estimator: nothing to forward."""

    @property
    def in_keys(self) -> list[NestedKey]:
        """What :meth:`forward` reads."""
        k = self.tensor_keys
        return [k.agent_observation, k.agent_action, k.expert_observation, k.expert_action]

    @staticmethod
    def _get(td: TensorDictBase, key: NestedKey) -> torch.Tensor:
        value = td.get(key, None)
        if value is None:
            present = sorted(_name(k) for k in td.keys(include_nested=True, leaves_only=True))
            raise KeyError(
                f"GAILDiscriminatorLoss: input key {_name(key)} is missing; "
                f"present keys: {', '.join(present)}"
            )
        return value

    def _features(
        self, td: TensorDictBase, obs_key: NestedKey, act_key: NestedKey, side: str
    ) -> torch.Tensor:
        """The ``side`` pairs as ``[N, features]``."""
        x = self.discriminator.module.features(self._get(td, obs_key), self._get(td, act_key), name=side)
        x = x.reshape(-1, x.shape[-1])
        if x.shape[0] == 0:
            raise ValueError(f"GAILDiscriminatorLoss: the {side} batch ({_name(obs_key)}) is empty")
        return x

    def _penalty(self, expert: torch.Tensor, agent: torch.Tensor, active: torch.Tensor) -> torch.Tensor:
        """WGAN-GP term per seed [S]: (||grad_x logit(x)|| - 1)^2 on random points between random
        expert/agent pairs of that seed, drawn from the seed's generator (``generators``, else the global
        one); a seed that is not ``active`` draws nothing (its stream stays where its solo run's would)."""
        s, n_e, n_a = expert.shape[0], expert.shape[1], agent.shape[1]
        n, device = min(n_e, n_a), expert.device
        gens = self.generators or [None] * s
        picks_e, picks_a, alphas = [], [], []
        for g, on in zip(gens, active.tolist(), strict=True):
            if on:
                picks_e.append(torch.randperm(n_e, generator=g)[:n])
                picks_a.append(torch.randperm(n_a, generator=g)[:n])
                alphas.append(torch.rand(n, 1, generator=g, dtype=expert.dtype))
            else:
                picks_e.append(torch.arange(n))
                picks_a.append(torch.arange(n))
                alphas.append(torch.zeros(n, 1, dtype=expert.dtype))
        rows = torch.arange(s)[:, None]
        pick_e, pick_a = torch.stack(picks_e).to(device), torch.stack(picks_a).to(device)
        alpha = torch.stack(alphas).to(device)
        head = self.discriminator.module.head
        with torch.enable_grad():
            mix = (alpha * expert[rows, pick_e] + (1 - alpha) * agent[rows, pick_a]).requires_grad_(True)
            (grad,) = torch.autograd.grad(head(mix).sum(), mix, create_graph=True)
        return self.gradient_penalty * ((grad.norm(dim=-1) - 1) ** 2).mean(1)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Per seed ``[S]``: losses ``loss_discriminator`` and ``loss_gradient_penalty`` plus detached
        diagnostics. Inputs are seed-major (``[S, N]`` or ``[S * N]`` leading shape); an optional root
        ``"active"`` entry ``[S]`` (bool) names the seeds that take this step (the others draw no penalty
        points: their loss is computed but must not be optimised).

        Diagnostics: ``accuracy_expert`` is the share of expert pairs with D > 0.5, ``accuracy_agent`` the
        share of agent pairs with D < 0.5, ``d_expert`` / ``d_agent`` the mean D on each side.
        """
        k = self.tensor_keys
        s = self.discriminator.module.n_seeds
        expert = self._features(tensordict, k.expert_observation, k.expert_action, "expert")
        agent = self._features(tensordict, k.agent_observation, k.agent_action, "agent")
        expert, agent = expert.reshape(s, -1, expert.shape[-1]), agent.reshape(s, -1, agent.shape[-1])
        n_e = expert.shape[1]
        logits = self.discriminator.module.head(torch.cat([expert, agent], dim=1))
        if logits.shape != (s, n_e + agent.shape[1], 1):
            raise ValueError(
                "GAILDiscriminatorLoss: the discriminator must map [S, N, D] to [S, N, 1] logits, "
                f"got {tuple(logits.shape)}"
            )
        logit_e, logit_a = logits[:, :n_e, 0], logits[:, n_e:, 0]
        bce = F.binary_cross_entropy_with_logits
        loss = bce(logit_e, torch.ones_like(logit_e), reduction="none").mean(1) + bce(
            logit_a, torch.zeros_like(logit_a), reduction="none"
        ).mean(1)
        if self.gradient_penalty > 0:
            active = tensordict.get("active", None)
            active = torch.ones(s, dtype=torch.bool) if active is None else active.reshape(s).cpu()
            penalty = self._penalty(expert, agent, active)
        else:
            penalty = torch.zeros_like(loss)
        with torch.no_grad():
            out = {
                "accuracy_expert": (logit_e > 0).to(loss.dtype).mean(1),
                "accuracy_agent": (logit_a < 0).to(loss.dtype).mean(1),
                "d_expert": _sigmoid(logit_e).mean(1),
                "d_agent": _sigmoid(logit_a).mean(1),
            }
        return TensorDict(
            {"loss_discriminator": loss, "loss_gradient_penalty": penalty, **out}, batch_size=[s]
        )

    @torch.no_grad()
    def reward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Write the learning reward ``r = -log(1 - D(o, a)) = softplus(logit)`` at the ``reward`` key.

        It has the observation's leading shape plus ``[1]`` (``[B, T, n_agents, 1]`` for a rollout batch).
        With D = sigmoid(logit), 1 - D = sigmoid(-logit), so -log(1 - D) = softplus(logit): the stable form
        never takes the log of a saturated probability. It is >= 0 and rises as the pair looks expert-like.
        Returns ``tensordict``, edited in place.
        """
        k = self.tensor_keys
        obs, act = self._get(tensordict, k.observation), self._get(tensordict, k.action)
        obs_in, act_in = self.discriminator.in_keys
        inputs = TensorDict({obs_in: obs, act_in: act}, batch_size=obs.shape[:-1], device=obs.device)
        logit = self.discriminator(inputs).get(self.discriminator.out_keys[0])
        tensordict.set(k.reward, _softplus(logit))
        return tensordict
