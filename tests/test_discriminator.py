"""The group discriminator: its TensorDict keys, its own normalisation and one-hot encoding, its layers,
and the one-line refusals of bad arguments and inputs."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F
from tensordict import TensorDict
from torch import nn

from magaisil.discriminator import make_discriminator
from magaisil.models import ObservationNormalizer


def test_discriminator_keys_normalises_and_one_hots_itself() -> None:
    torch.manual_seed(0)
    norm = ObservationNormalizer(3)
    norm.mean.copy_(torch.tensor([1.0, -1.0, 0.0]))
    norm.std.copy_(torch.tensor([2.0, 0.5, 1.0]))
    disc = make_discriminator(group="follower", obs_dim=3, n_actions=4, normalizer=norm, hidden=(8,))
    assert disc.in_keys == [("follower", "observation"), ("follower", "action")]
    assert disc.out_keys == [("follower", "logit")]
    obs, act = torch.randn(5, 2, 3), torch.randint(4, (5, 2))
    td = disc(TensorDict({"follower": {"observation": obs, "action": act}}, batch_size=[5, 2]))
    logit = td.get(("follower", "logit"))
    assert logit.shape == (5, 2, 1)
    by_hand = disc.module.body(torch.cat([(obs - norm.mean) / norm.std, F.one_hot(act, 4).float()], -1))
    torch.testing.assert_close(logit, by_hand)
    # a one-hot float action and an index of shape [..., 1] are the same input
    torch.testing.assert_close(disc.module(obs, F.one_hot(act, 4).float()), logit)
    torch.testing.assert_close(disc.module(obs, act[..., None]), logit)
    assert disc.module.normalizer is norm  # shared with the group's actor and critic, not copied


def test_discriminator_layers_and_no_spectral_norm() -> None:
    plain = make_discriminator(group="leader", obs_dim=6, n_actions=5)
    body = plain.module.body.mlp
    assert body.params["0", "weight"].shape == (1, 64, 11)  # [seeds, out, obs + one-hot actions]
    assert [body.params[str(i), "weight"].shape[1] for i in (0, 2, 4)] == [64, 64, 1]
    relu = make_discriminator(group="leader", obs_dim=8, n_actions=5, hidden=(32,), activation=nn.ReLU)
    assert relu.module(torch.zeros(2, 8), torch.zeros(2).long()).shape == (2, 1)
    with pytest.raises(ValueError, match="discriminator.spectral_norm: not supported with seed-stacked"):
        make_discriminator(group="leader", obs_dim=8, n_actions=5, spectral_norm=True)


def test_discriminator_rejects_bad_arguments_and_inputs() -> None:
    with pytest.raises(ValueError, match="hidden must hold positive ints"):
        make_discriminator(group="leader", obs_dim=6, n_actions=5, hidden=(0,))
    with pytest.raises(ValueError, match="obs_dim must be a positive int"):
        make_discriminator(group="leader", obs_dim=0, n_actions=5)
    with pytest.raises(ValueError, match="group must be a non-empty str"):
        make_discriminator(group="", obs_dim=6, n_actions=5)
    with pytest.raises(ValueError, match=r"normalizer \[1, 4\] != \[1 seeds, obs_dim 6\]"):
        make_discriminator(group="leader", obs_dim=6, n_actions=5, normalizer=ObservationNormalizer(4))
    disc = make_discriminator(group="leader", obs_dim=2, n_actions=3).module
    with pytest.raises(ValueError, match=r"one-hot of shape \(4, 3\)"):
        disc(torch.zeros(4, 2), torch.zeros(4, 2))
    with pytest.raises(ValueError, match=r"values must lie in \[0, 3\), got \[-1, 0\]"):
        disc(torch.zeros(2, 2), torch.tensor([-1, 0]))
