"""SeedPPOLoss computes torchrl's ClipPPOLoss: on one seed, the same inputs give the same three losses, the
same entropy and the same gradients (clipping active on some rows, the advantage standardised)."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import ProbabilisticActor
from torchrl.objectives import ClipPPOLoss

from magaisil.objectives.ppo import SeedPPOLoss

M, N_AGENTS, OBS, ACTIONS = 12, 2, 3, 5
COEFFS = {"clip_epsilon": 0.2, "entropy_coeff": 0.01, "critic_coeff": 0.5}


def nets() -> tuple[TensorDictModule, TensorDictModule]:
    torch.manual_seed(0)
    actor = TensorDictModule(nn.Linear(OBS, ACTIONS), in_keys=["observation"], out_keys=["logits"])
    critic = TensorDictModule(nn.Linear(OBS, 1), in_keys=["observation"], out_keys=["state_value"])
    return actor, critic


def batch(actor: TensorDictModule) -> TensorDict:
    """``M`` rows of ``N_AGENTS`` agents; the behaviour policy's logits are the actor's plus noise, so that
    the ratios spread past the clip range."""
    g = torch.Generator().manual_seed(1)
    obs = torch.randn(M, N_AGENTS, OBS, generator=g)
    with torch.no_grad():
        behaviour = actor.module(obs) + 0.8 * torch.randn(M, N_AGENTS, ACTIONS, generator=g)
    action = torch.distributions.Categorical(logits=behaviour).sample()
    return TensorDict(
        {
            "observation": obs,
            "action": action,
            "action_log_prob": torch.log_softmax(behaviour, -1).gather(-1, action[..., None])[..., 0],
            "advantage": 3.0 * torch.randn(M, N_AGENTS, 1, generator=g) + 1.0,
            "value_target": torch.randn(M, N_AGENTS, 1, generator=g),
        },
        batch_size=[M, N_AGENTS],
    )


def grads(modules: tuple[nn.Module, ...]) -> list[torch.Tensor]:
    out = [p.grad.clone() for m in modules for p in m.parameters()]
    for m in modules:
        m.zero_grad()
    return out


@pytest.mark.parametrize("normalize_advantage", [True, False])
def test_seed_ppo_loss_equals_torchrl_clip_ppo_loss_on_one_seed(normalize_advantage: bool) -> None:
    actor, critic = nets()
    td = batch(actor)

    policy = ProbabilisticActor(
        actor,
        in_keys=["logits"],
        out_keys=["action"],
        distribution_class=torch.distributions.Categorical,
        return_log_prob=True,
    )
    reference = ClipPPOLoss(
        policy,
        critic,
        **COEFFS,
        loss_critic_type="smooth_l1",
        normalize_advantage=normalize_advantage,
        functional=False,
    )
    reference.set_keys(sample_log_prob="action_log_prob", value="state_value")
    # every row valid: torchrl then standardises as SeedPPOLoss does (population std, clamped at 1e-4)
    theirs = reference(td.clone().set("shifted_valid", torch.ones(M, N_AGENTS, dtype=torch.bool)))
    assert 0.1 < float(theirs["clip_fraction"]) < 0.9  # the clipped branch is exercised, and the other
    (theirs["loss_objective"] + theirs["loss_critic"] + theirs["loss_entropy"]).backward()
    expected = grads((actor, critic))

    ours = SeedPPOLoss(actor, critic, **COEFFS, normalize_advantage=normalize_advantage)
    # [S=1, M] at the root (each row's entries [1, M, n_agents, ...]), as the algorithm's minibatches are
    seed = TensorDict(td.to_dict(), batch_size=[M]).unsqueeze(0)
    seed.set("mask", torch.ones(1, M, dtype=torch.bool))
    out = ours(seed)
    assert out.batch_size == torch.Size([1])
    for key in ("loss_objective", "loss_critic", "loss_entropy", "entropy"):
        torch.testing.assert_close(out[key][0], theirs[key].detach(), rtol=1e-6, atol=1e-7)
    (out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]).sum().backward()
    for mine, theirs_grad in zip(grads((actor, critic)), expected):
        torch.testing.assert_close(mine, theirs_grad, rtol=1e-5, atol=1e-7)


def test_each_seed_is_reduced_over_its_own_valid_rows_only() -> None:
    """Two seeds in one minibatch, the second padded: each seed's losses are ClipPPOLoss's on its own rows
    (the padding, garbage here, reaches neither the means nor the advantage standardisation)."""
    actor, critic = nets()
    td = batch(actor)
    valid = 7
    policy = ProbabilisticActor(
        actor,
        in_keys=["logits"],
        out_keys=["action"],
        distribution_class=torch.distributions.Categorical,
        return_log_prob=True,
    )
    reference = ClipPPOLoss(
        policy, critic, **COEFFS, loss_critic_type="smooth_l1", normalize_advantage=True, functional=False
    )
    reference.set_keys(sample_log_prob="action_log_prob", value="state_value")

    def theirs(rows: TensorDict) -> TensorDict:
        return reference(rows.clone().set("shifted_valid", torch.ones(*rows.batch_size, dtype=torch.bool)))

    padded = td.clone()
    padded["advantage"][valid:] = 1e6
    padded["value_target"][valid:] = -1e6
    seeds = torch.stack([TensorDict(t.to_dict(), batch_size=[M]) for t in (td, padded)])  # [S=2, M]
    seeds.set("mask", torch.stack([torch.ones(M, dtype=torch.bool), torch.arange(M) < valid]))
    out = SeedPPOLoss(actor, critic, **COEFFS, normalize_advantage=True)(seeds)
    assert out.batch_size == torch.Size([2])
    for s, rows in enumerate((td, td[:valid])):
        expected = theirs(rows)
        for key in ("loss_objective", "loss_critic", "loss_entropy", "entropy"):
            torch.testing.assert_close(out[key][s], expected[key].detach(), rtol=1e-6, atol=1e-7)
    assert not torch.allclose(out["loss_objective"][0], out["loss_objective"][1])  # the seeds differ
