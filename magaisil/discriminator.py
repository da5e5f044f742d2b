"""The discriminator ``D_g(o, a)`` of each agent group (GAIL's reward, paper's Methodology): its own
seed-stacked MLP body over the group's normalised observation and one-hot action.

Its :class:`~magaisil.models.ObservationNormalizer` is the group's, shared with the actor and critic.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from tensordict.nn import TensorDictModule
from torch import nn

from magaisil.models import ObservationNormalizer, SeedMLP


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
        self.obs_dim = normalizer.dim
        self.n_actions = n_actions

    @property
    def n_seeds(self) -> int:
        return self.normalizer.n_seeds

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
        """``[S * N, obs_dim + n_actions]`` (or ``[S, N, ...]``) seed-major raw features -> ``[..., 1]``
        logits, each seed's rows through its own network."""
        obs, act = features[..., : self.obs_dim], features[..., self.obs_dim :]
        x = torch.cat([self.normalizer(obs), act], dim=-1)
        return self.body(x.unsqueeze(-2)).squeeze(-2)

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
    seeds: Sequence[int] = (0,),
    device: torch.device | str = "cpu",
    exact: bool = True,
) -> TensorDictModule:
    """The group's discriminator: in_keys ``(group, "observation"), (group, "action")``, out key
    ``(group, "logit")``. ``normalizer`` defaults to the identity scaling (mean 0, std 1).

    One network per seed (``seeds``), stacked (:class:`SeedMLP`). ``spectral_norm`` is refused: its power
    iteration is per weight matrix and does not apply to stacked seeds (no configuration uses it; the
    gradient penalty is the regulariser that remains).
    """
    if spectral_norm:
        raise ValueError("discriminator.spectral_norm: not supported with seed-stacked networks; use false")
    if not isinstance(group, str) or not group:
        raise ValueError(f"make_discriminator: group must be a non-empty str, got {group!r}")
    for name, value in (("obs_dim", obs_dim), ("n_actions", n_actions)):
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"make_discriminator: {name} must be a positive int, got {value!r}")
    hidden = tuple(hidden)
    if any(not isinstance(h, int) or h < 1 for h in hidden):
        raise ValueError(f"make_discriminator: hidden must hold positive ints, got {hidden!r}")
    normalizer = normalizer or ObservationNormalizer(obs_dim, len(seeds)).to(device)
    if normalizer.dim != obs_dim or normalizer.n_seeds != len(seeds):
        raise ValueError(
            f"make_discriminator: normalizer [{normalizer.n_seeds}, {normalizer.dim}] != "
            f"[{len(seeds)} seeds, obs_dim {obs_dim}]"
        )
    body = SeedMLP(
        obs_dim + n_actions,
        1,
        1,
        hidden,
        seeds=seeds,
        name=f"discriminator/{group}",
        share=True,
        activation=activation,
        device=device,
        exact=exact,
    )
    net = GroupDiscriminator(normalizer, n_actions, body)
    return TensorDictModule(
        net, in_keys=[(group, "observation"), (group, "action")], out_keys=[(group, "logit")]
    )
