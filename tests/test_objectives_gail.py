import math

import pytest
import torch
from tensordict import TensorDict
from torch import nn

from magaisil.objectives import GAILDiscriminatorLoss, make_discriminator

OBS, N_ACT = 2, 3


def linear_disc(weight: list[float], bias: float = 0.0) -> nn.Linear:
    """logit = weight . cat([obs, one_hot(action)]) + bias, so every number below is computable by hand."""
    disc = nn.Linear(OBS + N_ACT, 1)
    with torch.no_grad():
        disc.weight.copy_(torch.tensor([weight]))
        disc.bias.fill_(bias)
    return disc


def batch(agent_obs, agent_act, expert_obs, expert_act, group: str = "leader") -> TensorDict:
    return TensorDict(
        {
            ("agent", group, "observation"): agent_obs,
            ("agent", group, "action"): agent_act,
            ("expert", group, "observation"): expert_obs,
            ("expert", group, "action"): expert_act,
        },
        batch_size=[],
    )


def first_feature(values: list[float]) -> torch.Tensor:
    """Observations whose first entry is ``values`` and second 0."""
    return torch.stack([torch.tensor(values), torch.zeros(len(values))], dim=-1)


def test_reward_is_softplus_of_logit_and_stable():
    loss = GAILDiscriminatorLoss(linear_disc([1, 0, 0, 0, 0]), group="leader", n_actions=N_ACT)
    r = loss.reward(first_feature([0.0, 2.0, -30.0, 100.0]), torch.tensor([0, 1, 2, 0]))
    assert r.shape == (4, 1)
    assert r[0, 0].item() == pytest.approx(math.log(2))  # D = 1/2 -> -log(1/2)
    assert r[1, 0].item() == pytest.approx(math.log(1 + math.e**2))
    assert r[2, 0].item() == pytest.approx(math.exp(-30), rel=1e-4)
    assert r[3, 0].item() == pytest.approx(100.0)  # -log(1 - sigmoid(100)) would be inf in float32
    assert not r.requires_grad


def test_reward_uses_one_hot_action():
    # weights on the one-hot part: action 0 -> logit 0, action 1 -> 1, action 2 -> -1
    loss = GAILDiscriminatorLoss(linear_disc([0, 0, 0, 1, -1]), group="leader", n_actions=N_ACT)
    r = loss.reward(torch.zeros(3, OBS), torch.tensor([[0], [1], [2]]))
    expected = [math.log(2), math.log(1 + math.e), math.log(1 + math.exp(-1))]
    assert r.squeeze(-1).tolist() == pytest.approx(expected)


def test_hand_made_losses_and_accuracies():
    loss = GAILDiscriminatorLoss(linear_disc([1, 0, 0, 0, 0]), group="leader", n_actions=N_ACT)
    expert_logits, agent_logits = [2.0, -1.0, 3.0, 0.5], [-1.0, 1.0, -2.0]
    out = loss(
        batch(
            first_feature(agent_logits),
            torch.tensor([0, 1, 2]),
            first_feature(expert_logits),
            torch.zeros(4).long(),
        )
    )
    assert out["accuracy_expert"].item() == pytest.approx(3 / 4)  # 2, 3 and 0.5 are > 0
    assert out["accuracy_agent"].item() == pytest.approx(2 / 3)  # -1 and -2 are < 0

    def sig(z: float) -> float:
        return 1 / (1 + math.exp(-z))

    assert out["d_expert"].item() == pytest.approx(sum(map(sig, expert_logits)) / 4)
    assert out["d_agent"].item() == pytest.approx(sum(map(sig, agent_logits)) / 3)
    bce_expert = sum(-math.log(sig(z)) for z in expert_logits) / 4
    bce_agent = sum(-math.log(1 - sig(z)) for z in agent_logits) / 3
    assert out["loss_discriminator"].item() == pytest.approx(bce_expert + bce_agent)
    assert out["loss_gradient_penalty"].item() == 0.0
    assert not out["accuracy_expert"].requires_grad


def test_gradients_reach_discriminator_not_inputs():
    torch.manual_seed(0)
    disc = make_discriminator(OBS, N_ACT, hidden=(8,))
    loss = GAILDiscriminatorLoss(disc, group="follower", n_actions=N_ACT)
    owner = nn.Linear(1, OBS)  # stands in for whatever produced the observations
    agent_obs = owner(torch.randn(5, 1))
    expert_obs = torch.randn(6, OBS, requires_grad=True)
    out = loss(
        batch(agent_obs, torch.randint(N_ACT, (5,)), expert_obs, torch.randint(N_ACT, (6,)), "follower")
    )
    out["loss_discriminator"].backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in disc.parameters())
    assert owner.weight.grad is None and expert_obs.grad is None


def test_gradient_penalty_exact_on_linear_discriminator():
    # grad_x logit = w everywhere, so GP = lambda * (|w| - 1)^2 = 10 * (5 - 1)^2 with w = (3, 4, 0, 0, 0),
    # and d GP / d w = lambda * 2 (|w| - 1) w / |w| = 10 * 8 * (0.6, 0.8) = (48, 64).
    torch.manual_seed(0)
    disc = linear_disc([3, 4, 0, 0, 0])
    loss = GAILDiscriminatorLoss(disc, group="leader", n_actions=N_ACT, gradient_penalty=10.0)
    out = loss(
        batch(
            torch.randn(4, OBS), torch.randint(N_ACT, (4,)), torch.randn(7, OBS), torch.randint(N_ACT, (7,))
        )
    )
    gp = out["loss_gradient_penalty"]
    assert gp.item() == pytest.approx(160.0)
    gp.backward()
    assert disc.weight.grad[0].tolist() == pytest.approx([48.0, 64.0, 0.0, 0.0, 0.0], rel=1e-5)


def test_gradient_penalty_positive_and_differentiable_on_mlp():
    torch.manual_seed(1)
    disc = make_discriminator(OBS, N_ACT, hidden=(16, 16))
    loss = GAILDiscriminatorLoss(disc, group="leader", n_actions=N_ACT, gradient_penalty=1.0)
    out = loss(
        batch(
            torch.randn(8, OBS), torch.randint(N_ACT, (8,)), torch.randn(8, OBS), torch.randint(N_ACT, (8,))
        )
    )
    assert out["loss_gradient_penalty"].item() > 0
    out["loss_gradient_penalty"].backward()
    assert disc[0].weight.grad is not None and disc[0].weight.grad.abs().sum() > 0


def test_training_makes_expert_pairs_earn_more_reward():
    torch.manual_seed(0)
    disc = make_discriminator(OBS, N_ACT, hidden=(16,))
    loss = GAILDiscriminatorLoss(disc, group="leader", n_actions=N_ACT, gradient_penalty=0.1)
    expert_obs, agent_obs = torch.randn(64, OBS) + 2.0, torch.randn(64, OBS) - 2.0
    expert_act, agent_act = torch.zeros(64, dtype=torch.long), torch.full((64,), 2)
    td = batch(agent_obs, agent_act, expert_obs, expert_act)
    before = loss.reward(expert_obs, expert_act).mean() - loss.reward(agent_obs, agent_act).mean()
    opt = torch.optim.Adam(disc.parameters(), lr=1e-2)
    for _ in range(60):
        out = loss(td)
        opt.zero_grad()
        (out["loss_discriminator"] + out["loss_gradient_penalty"]).backward()
        opt.step()
    out = loss(td)
    assert out["accuracy_expert"].item() == 1.0 and out["accuracy_agent"].item() == 1.0
    assert out["d_expert"].item() > 0.8 > 0.2 > out["d_agent"].item()
    after = loss.reward(expert_obs, expert_act).mean() - loss.reward(agent_obs, agent_act).mean()
    assert after > before and after > 1.0


def test_nested_multi_agent_batch_shapes():
    loss = GAILDiscriminatorLoss(linear_disc([1, 0, 0, 0, 0]), group="follower", n_actions=N_ACT)
    agent_obs = torch.zeros(2, 3, 2, OBS)
    agent_obs[..., 0] = torch.arange(12.0).reshape(2, 3, 2) - 6  # logits -6..5
    out = loss(
        batch(
            agent_obs,
            torch.randint(N_ACT, (2, 3, 2)),
            torch.ones(5, OBS),
            torch.ones(5, 1).long(),
            "follower",
        )
    )
    assert out["accuracy_agent"].item() == pytest.approx(6 / 12)  # -6..-1 are < 0
    assert out["accuracy_expert"].item() == 1.0
    assert out["d_agent"].item() == pytest.approx(torch.sigmoid(torch.arange(12.0) - 6).mean().item())
    assert loss.reward(agent_obs, torch.zeros(2, 3, 2).long()).shape == (2, 3, 2, 1)


def test_invalid_inputs_fail_with_clear_messages():
    loss = GAILDiscriminatorLoss(linear_disc([1, 0, 0, 0, 0]), group="leader", n_actions=N_ACT)
    with pytest.raises(ValueError, match=r"action.*\[0, 3\)"):
        loss.reward(torch.zeros(2, OBS), torch.tensor([0, 3]))
    with pytest.raises(ValueError, match="shape"):
        loss.reward(torch.zeros(2, OBS), torch.tensor([0, 1, 2]))
    td = batch(
        torch.zeros(2, OBS), torch.zeros(2).long(), torch.zeros(2, OBS), torch.zeros(2).long(), "follower"
    )
    with pytest.raises(KeyError, match=r"expert\.leader\.observation is missing"):
        loss(td)
    with pytest.raises(ValueError, match="gradient_penalty"):
        GAILDiscriminatorLoss(nn.Linear(5, 1), group="leader", n_actions=N_ACT, gradient_penalty=-1.0)
    with pytest.raises(ValueError, match="n_actions"):
        GAILDiscriminatorLoss(nn.Linear(5, 1), group="leader", n_actions=0)


def test_make_discriminator_shapes_and_spectral_norm():
    plain = make_discriminator(6, 5)
    assert plain(torch.zeros(3, 4, 11)).shape == (3, 4, 1)
    assert [m.out_features for m in plain if isinstance(m, nn.Linear)] == [64, 64, 1]
    normed = make_discriminator(8, 5, hidden=(32,), activation=nn.ReLU, spectral_norm=True)
    assert normed(torch.zeros(2, 13)).shape == (2, 1)
    assert all(hasattr(m, "parametrizations") for m in normed if isinstance(m, nn.Linear))
    with pytest.raises(ValueError, match="hidden"):
        make_discriminator(6, 5, hidden=(0,))
