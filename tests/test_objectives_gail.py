"""GAILDiscriminatorLoss against hand computations, and its key contract as torchrl tests its losses."""

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn

from magaisil.discriminator import make_discriminator
from magaisil.objectives import GAILDiscriminatorLoss

OBS, N_ACT = 2, 3


def weight_of(disc, layer: int = 0) -> torch.Tensor:
    """Layer ``layer``'s weight [seeds, out, in] of the discriminator's stacked MLP body."""
    return disc.module.body.mlp.params[str(layer), "weight"]


def bias_of(disc, layer: int = 0) -> torch.Tensor:
    return disc.module.body.mlp.params[str(layer), "bias"]


def linear_disc(weight: list[float], bias: float = 0.0, group: str = "leader", std: float = 1.0):
    """logit = weight . cat([obs / std, one_hot(action)]) + bias: every number below is computable by hand."""
    disc = make_discriminator(group=group, obs_dim=OBS, n_actions=N_ACT, hidden=())
    with torch.no_grad():
        weight_of(disc).copy_(torch.tensor([[weight]]))
        bias_of(disc).fill_(bias)
        disc.module.normalizer.std.fill_(std)
    return disc


def group_loss(disc, group: str = "leader", gradient_penalty: float = 0.0) -> GAILDiscriminatorLoss:
    """The loss with the nested keys of one agent group, as MAGAIL sets them."""
    loss = GAILDiscriminatorLoss(disc, gradient_penalty=gradient_penalty)
    loss.set_keys(
        agent_observation=("agent", group, "observation"),
        agent_action=("agent", group, "action"),
        expert_observation=("expert", group, "observation"),
        expert_action=("expert", group, "action"),
        observation=(group, "observation"),
        action=(group, "action"),
        reward=("next", group, "reward"),
    )
    return loss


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


def rollout_td(obs: torch.Tensor, act: torch.Tensor, group: str = "leader") -> TensorDict:
    return TensorDict({(group, "observation"): obs, (group, "action"): act}, batch_size=obs.shape[:1])


def reward_of(loss: GAILDiscriminatorLoss, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
    return loss.reward(rollout_td(obs, act)).get(("next", "leader", "reward"))


def first_feature(values: list[float]) -> torch.Tensor:
    """Observations whose first entry is ``values`` and second 0."""
    return torch.stack([torch.tensor(values), torch.zeros(len(values))], dim=-1)


def test_reward_is_softplus_of_logit_written_at_the_reward_key():
    loss = group_loss(linear_disc([1, 0, 0, 0, 0]))
    td = rollout_td(first_feature([0.0, 2.0, -30.0, 100.0]), torch.tensor([0, 1, 2, 0]))
    assert loss.reward(td) is td
    r = td.get(("next", "leader", "reward"))
    assert r.shape == (4, 1)
    assert r[0, 0].item() == pytest.approx(math.log(2))  # D = 1/2 -> -log(1/2)
    assert r[1, 0].item() == pytest.approx(math.log(1 + math.e**2))
    assert r[2, 0].item() == pytest.approx(math.exp(-30), rel=1e-4)
    assert r[3, 0].item() == pytest.approx(100.0)  # -log(1 - sigmoid(100)) would be inf in float32
    assert not r.requires_grad
    assert ("leader", "logit") not in td.keys(include_nested=True)  # only the reward is added


def test_reward_uses_one_hot_action_and_the_normalizer():
    # weights on the one-hot part: action 0 -> logit 0, action 1 -> 1, action 2 -> -1
    loss = group_loss(linear_disc([0, 0, 0, 1, -1]))
    r = reward_of(loss, torch.zeros(3, OBS), torch.tensor([[0], [1], [2]]))
    expected = [math.log(2), math.log(1 + math.e), math.log(1 + math.exp(-1))]
    assert r.squeeze(-1).tolist() == pytest.approx(expected)
    halved = group_loss(linear_disc([1, 0, 0, 0, 0], std=2.0))  # logit = obs_0 / 2
    r = reward_of(halved, first_feature([4.0]), torch.tensor([0]))
    assert r.item() == pytest.approx(math.log(1 + math.e**2))


def test_hand_made_losses_and_accuracies():
    loss = group_loss(linear_disc([1, 0, 0, 0, 0]))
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
    assert sorted(out.keys()) == sorted(loss.out_keys)


def test_gradients_reach_discriminator_only():
    torch.manual_seed(0)
    disc = make_discriminator(group="follower", obs_dim=OBS, n_actions=N_ACT, hidden=(8,))
    loss = group_loss(disc, "follower")
    owner = nn.Linear(1, OBS)  # stands in for whatever produced the observations
    agent_obs = owner(torch.randn(5, 1))
    expert_obs = torch.randn(6, OBS, requires_grad=True)
    out = loss(
        batch(agent_obs, torch.randint(N_ACT, (5,)), expert_obs, torch.randint(N_ACT, (6,)), "follower")
    )
    out["loss_discriminator"].backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in disc.parameters())
    assert owner.weight.grad is None and expert_obs.grad is None
    assert [n for n, _ in disc.named_parameters()] == [
        "module.body.mlp.params.0.weight",
        "module.body.mlp.params.0.bias",
        "module.body.mlp.params.2.weight",
        "module.body.mlp.params.2.bias",
    ]  # the normalizer's statistics are buffers, never trained


def test_gradient_penalty_exact_on_linear_discriminator():
    # grad_x logit = w everywhere, so GP = lambda * (|w| - 1)^2 = 10 * (5 - 1)^2 with w = (3, 4, 0, 0, 0),
    # and d GP / d w = lambda * 2 (|w| - 1) w / |w| = 10 * 8 * (0.6, 0.8) = (48, 64).
    torch.manual_seed(0)
    disc = linear_disc([3, 4, 0, 0, 0])
    loss = group_loss(disc, gradient_penalty=10.0)
    out = loss(
        batch(
            torch.randn(4, OBS), torch.randint(N_ACT, (4,)), torch.randn(7, OBS), torch.randint(N_ACT, (7,))
        )
    )
    gp = out["loss_gradient_penalty"]
    assert gp.item() == pytest.approx(160.0)
    gp.backward()
    assert weight_of(disc).grad[0, 0].tolist() == pytest.approx([48.0, 64.0, 0.0, 0.0, 0.0], rel=1e-5)


def test_gradient_penalty_differentiates_the_raw_observation():
    # With std 2 the logit is w . obs / 2, so the gradient in the raw (observation, one-hot) space, where the
    # penalty interpolates, is (1.5, 2): GP = 10 * (2.5 - 1)^2.
    torch.manual_seed(0)
    loss = group_loss(linear_disc([3, 4, 0, 0, 0], std=2.0), gradient_penalty=10.0)
    out = loss(
        batch(
            torch.randn(4, OBS), torch.randint(N_ACT, (4,)), torch.randn(5, OBS), torch.randint(N_ACT, (5,))
        )
    )
    assert out["loss_gradient_penalty"].item() == pytest.approx(22.5)


def test_gradient_penalty_positive_and_differentiable_on_mlp():
    torch.manual_seed(1)
    disc = make_discriminator(group="leader", obs_dim=OBS, n_actions=N_ACT, hidden=(16, 16))
    loss = group_loss(disc, gradient_penalty=1.0)
    out = loss(
        batch(
            torch.randn(8, OBS), torch.randint(N_ACT, (8,)), torch.randn(8, OBS), torch.randint(N_ACT, (8,))
        )
    )
    assert out["loss_gradient_penalty"].item() > 0
    out["loss_gradient_penalty"].backward()
    first = weight_of(disc).grad
    assert first is not None and first.abs().sum() > 0


def test_the_penalty_draws_from_each_seeds_own_generator_and_an_inactive_seed_draws_nothing():
    """``generators`` (one per seed, the algorithm's seeds' sample streams) pick the penalty's pairs; the
    global stream is left alone, and a seed outside ``active`` keeps its stream where it was."""
    torch.manual_seed(1)
    disc = make_discriminator(group="leader", obs_dim=OBS, n_actions=N_ACT, hidden=(16,), seeds=[0, 1])
    streams = [torch.Generator().manual_seed(5), torch.Generator().manual_seed(6)]
    loss = GAILDiscriminatorLoss(disc, gradient_penalty=1.0, generators=streams)
    expert, agent = torch.randn(2, 6, OBS + N_ACT), torch.randn(2, 4, OBS + N_ACT)
    states = [g.get_state() for g in streams]
    global_state = torch.get_rng_state()
    first = loss._penalty(expert, agent, torch.tensor([True, False]))
    assert torch.equal(torch.get_rng_state(), global_state)
    assert not torch.equal(streams[0].get_state(), states[0]) and torch.equal(
        streams[1].get_state(), states[1]
    )
    streams[0].set_state(states[0])
    again = loss._penalty(expert, agent, torch.tensor([True, False]))
    assert torch.equal(first[0], again[0])  # the same stream, the same pairs


def test_training_makes_expert_pairs_earn_more_reward():
    torch.manual_seed(0)
    disc = make_discriminator(group="leader", obs_dim=OBS, n_actions=N_ACT, hidden=(16,))
    loss = group_loss(disc, gradient_penalty=0.1)
    expert_obs, agent_obs = torch.randn(64, OBS) + 2.0, torch.randn(64, OBS) - 2.0
    expert_act, agent_act = torch.zeros(64, dtype=torch.long), torch.full((64,), 2)
    td = batch(agent_obs, agent_act, expert_obs, expert_act)

    def gap() -> torch.Tensor:
        return reward_of(loss, expert_obs, expert_act).mean() - reward_of(loss, agent_obs, agent_act).mean()

    before = gap()
    opt = torch.optim.Adam(disc.parameters(), lr=1e-2)
    for _ in range(60):
        out = loss(td)
        opt.zero_grad()
        (out["loss_discriminator"] + out["loss_gradient_penalty"]).backward()
        opt.step()
    out = loss(td)
    assert out["accuracy_expert"].item() == 1.0 and out["accuracy_agent"].item() == 1.0
    assert out["d_expert"].item() > 0.8 > 0.2 > out["d_agent"].item()
    after = gap()
    assert after > before and after > 1.0


def test_nested_multi_agent_batch_shapes():
    loss = group_loss(linear_disc([1, 0, 0, 0, 0], group="follower"), "follower")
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
    rollout = TensorDict(
        {
            "follower": TensorDict(
                {"observation": agent_obs, "action": torch.zeros(2, 3, 2).long()}, [2, 3, 2]
            )
        },
        batch_size=[2, 3],
    )
    reward = loss.reward(rollout).get(("next", "follower", "reward"))
    assert reward.shape == (2, 3, 2, 1)
    assert reward.squeeze(-1).flatten().tolist() == pytest.approx(
        torch.nn.functional.softplus(torch.arange(12.0) - 6).tolist()
    )


# --- the key contract -------------------------------------------------------------------------------------
def test_default_keys_in_keys_and_out_keys():
    loss = GAILDiscriminatorLoss(linear_disc([1, 0, 0, 0, 0]))
    assert loss.in_keys == [
        ("agent", "observation"),
        ("agent", "action"),
        ("expert", "observation"),
        ("expert", "action"),
    ]
    assert loss.tensor_keys.reward == ("next", "reward")
    assert loss.out_keys == [
        "loss_discriminator",
        "loss_gradient_penalty",
        "accuracy_expert",
        "accuracy_agent",
        "d_expert",
        "d_agent",
    ]
    grouped = group_loss(linear_disc([1, 0, 0, 0, 0]), "follower")
    assert ("expert", "follower", "action") in grouped.in_keys and len(grouped.in_keys) == 4


def test_set_keys_with_other_nested_keys():
    """Any nested keys work, and the discriminator still reads its own in_keys (torchrl's set_keys test)."""
    loss = GAILDiscriminatorLoss(linear_disc([1, 0, 0, 1, 0]))
    loss.set_keys(
        agent_observation=("collector", "auv", "obs"),
        agent_action=("collector", "auv", "act"),
        expert_observation=("demo", "obs"),
        expert_action="demo_action",
        observation=("auv", "obs"),
        action=("auv", "act"),
        reward=("next", "auv", "gail_reward"),
    )
    assert loss.in_keys == [
        ("collector", "auv", "obs"),
        ("collector", "auv", "act"),
        ("demo", "obs"),
        "demo_action",
    ]
    td = TensorDict(
        {
            ("collector", "auv", "obs"): first_feature([-1.0, -2.0]),
            ("collector", "auv", "act"): torch.tensor([0, 0]),
            ("demo", "obs"): first_feature([3.0]),
            "demo_action": torch.tensor([1]),
        },
        batch_size=[],
    )
    out = loss(td)
    assert out["accuracy_agent"].item() == 1.0 and out["accuracy_expert"].item() == 1.0
    assert out["d_expert"].item() == pytest.approx(torch.sigmoid(torch.tensor(4.0)).item())  # 3 + one-hot 1
    step = TensorDict(
        {("auv", "obs"): first_feature([0.5]), ("auv", "act"): torch.tensor([1])}, batch_size=[1]
    )
    loss.reward(step)
    assert step.get(("next", "auv", "gail_reward")).item() == pytest.approx(math.log(1 + math.exp(1.5)))
    loss.set_keys(reward=None)  # None restores the default
    assert loss.tensor_keys.reward == ("next", "reward")
    with pytest.raises(ValueError, match="not an accepted tensordict key"):
        loss.set_keys(collector_observation=("x",))


def test_missing_keys_fail_naming_the_key():
    loss = group_loss(linear_disc([1, 0, 0, 0, 0]))
    td = batch(
        torch.zeros(2, OBS), torch.zeros(2).long(), torch.zeros(2, OBS), torch.zeros(2).long(), "follower"
    )
    with pytest.raises(KeyError, match=r"expert\.leader\.observation is missing"):
        loss(td)
    del td["agent", "follower", "action"]
    td["expert", "leader", "observation"] = torch.zeros(2, OBS)
    td["expert", "leader", "action"] = torch.zeros(2).long()
    with pytest.raises(KeyError, match=r"agent\.leader\.observation is missing"):
        loss(td)
    with pytest.raises(KeyError, match=r"leader\.action is missing"):
        loss.reward(TensorDict({("leader", "observation"): torch.zeros(2, OBS)}, batch_size=[2]))


def test_invalid_inputs_fail_with_clear_messages():
    loss = group_loss(linear_disc([1, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match=r"action.*\[0, 3\)"):
        reward_of(loss, torch.zeros(2, OBS), torch.tensor([0, 3]))
    with pytest.raises(ValueError, match=r"agent action: integer actions must have shape"):
        loss(batch(torch.zeros(2, OBS), torch.zeros(3).long(), torch.zeros(2, OBS), torch.zeros(2).long()))
    with pytest.raises(ValueError, match=r"expert observation must be a float tensor \[\.\.\., 2\]"):
        loss(batch(torch.zeros(2, OBS), torch.zeros(2).long(), torch.zeros(2, 5), torch.zeros(2).long()))
    with pytest.raises(ValueError, match="agent batch .* is empty"):
        loss(batch(torch.zeros(0, OBS), torch.zeros(0).long(), torch.zeros(2, OBS), torch.zeros(2).long()))
    with pytest.raises(ValueError, match="gradient_penalty"):
        GAILDiscriminatorLoss(linear_disc([1, 0, 0, 0, 0]), gradient_penalty=-1.0)
    with pytest.raises(TypeError, match="must be a TensorDictModule"):
        GAILDiscriminatorLoss(nn.Linear(5, 1))  # type: ignore[arg-type]
    plain = TensorDictModule(nn.Linear(5, 1), in_keys=["x", "a"], out_keys=["logit"])
    with pytest.raises(TypeError, match=r"features\(\) and head\(\)"):
        GAILDiscriminatorLoss(plain)
