"""The network builders: observation scaling and the one actor/critic factory that training and evaluation
share (the discriminator: tests/test_discriminator.py)."""

from __future__ import annotations

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from tensordict import TensorDict
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type

from magaisil.algorithms import algorithm_class
from magaisil.data.demos import DemoStore, demo_paths
from magaisil.envs.config import env_config
from magaisil.envs.geometry import task_from_dict
from magaisil.envs.torchrl_env import FormationEnv
from magaisil.evaluate import load_policy
from magaisil.models import ActorCriticFactory, ObservationNormalizer
from magaisil.train import CONF_DIR

B = 2


def make_cfg(*overrides: str):
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        return compose("train", overrides=[f"num_envs={B}", *overrides])


def make_env(followers: int = 2) -> FormationEnv:
    cfg = make_cfg(f"env.num_followers={followers}")
    task = task_from_dict(OmegaConf.to_container(cfg.task, resolve=True), "task1")
    return FormationEnv(task, env_config(OmegaConf.to_container(cfg.env, resolve=True)), num_envs=B, seed=0)


def n_params(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


# --- observation scaling ----------------------------------------------------------------------------------
def test_normalizer_fits_mean_and_clamped_std() -> None:
    norm = ObservationNormalizer(2)
    norm.fit(torch.tensor([[1.0, 5.0], [3.0, 5.0]]), 0)
    assert norm.mean.tolist() == [[2.0, 5.0]]  # [seeds, dim]
    assert norm.std[0].tolist() == pytest.approx([2**0.5, 0.1])  # a constant column gets min_std
    assert norm(torch.tensor([[2.0 + 2**0.5, 5.2]])).tolist()[0] == pytest.approx([1.0, 2.0])
    assert [n for n, _ in norm.named_parameters()] == []  # statistics are buffers: no optimiser moves them


# --- actor and critic factory ------------------------------------------------------------------------------
def test_factory_from_config_reads_dictconfig_and_plain_dict_alike() -> None:
    model = make_cfg().model
    a = ActorCriticFactory.from_config(model)
    b = ActorCriticFactory.from_config(OmegaConf.to_container(model))
    assert a == b == ActorCriticFactory(hidden=(64, 64), share_followers=True)
    with pytest.raises(ValueError, match=r"model.hidden must be a non-empty list of positive ints, got \[\]"):
        ActorCriticFactory.from_config({"hidden": [], "share_followers": True})


@pytest.mark.parametrize("share", [True, False])
def test_factory_actor_and_critic_on_the_env(share: bool) -> None:
    env = make_env(followers=2)
    factory = ActorCriticFactory(hidden=(16,), share_followers=share)
    torch.manual_seed(0)
    norm = ObservationNormalizer(env.observation_spec["follower", "observation"].shape[-1])
    actor, critic = factory.actor(env, "follower", norm), factory.critic(env, "follower", norm)
    td = critic(actor(env.reset()))
    assert td.get(("follower", "action")).shape == (B, 2)
    assert td.get(("follower", "action_log_prob")).shape == (B, 2)
    assert td.get(("follower", "logits")).shape == (B, 2, env.n_actions)
    assert td.get(("follower", "state_value")).shape == (B, 2, 1)
    obs_dim = norm.dim
    per_agent = (obs_dim * 16 + 16) + (16 * env.n_actions + env.n_actions)
    assert n_params(actor) == per_agent * (1 if share else 2)
    assert actor.module[0].module.normalizer is norm and critic.module.normalizer is norm


def test_evaluation_rebuilds_exactly_the_trained_actors() -> None:
    """load_policy (evaluation) and Algorithm (training) share the factory: a trained state loads into the
    evaluation actors with the same keys and gives the same greedy actions and logits."""
    cfg = make_cfg("algo=ippo", "env.num_followers=2", "model.hidden=[32]", "model.share_followers=false")
    env = make_env(followers=2)
    store = DemoStore.load(demo_paths("task1", "suboptimal")[0], device="cpu")
    algo = algorithm_class("ippo")([cfg], env, [store], torch.device("cpu"))
    state = {
        "config": OmegaConf.to_container(cfg, resolve=True),
        "algorithm": {"actors": algo.actors.state_dict()},
    }
    # The fitted normalizer statistics travel inside the actors' state (the normalizer is their first layer),
    # so the evaluation actors reproduce the training scaling too.
    assert algo.normalizers["leader"].std.ne(1).any()
    policy = load_policy(state, env)
    td = env.reset()
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        trained, rebuilt = algo.policy(td.clone()), policy(td.clone())
    for g in algo.groups:
        torch.testing.assert_close(rebuilt.get((g, "logits")), trained.get((g, "logits")))
        assert torch.equal(rebuilt.get((g, "action")), trained.get((g, "action")))


# --- rollout sampling ---------------------------------------------------------------------------------------
def test_seeded_categorical_draws_the_softmax_distribution() -> None:
    """Each action's frequency matches its softmax probability (a rare one included), per seed of a batch;
    greedy is the argmax; the log-prob is log_softmax at the drawn action. The 30-seed study suspected the
    sampler of a bias under one CPU capability: a bias shows as a frequency off by many standard errors."""
    from magaisil.models import SeededCategorical
    from magaisil.seeding import generators

    p = torch.tensor([0.001, 0.049, 0.6, 0.3, 0.05], dtype=torch.float64)
    seeds, rows = 4, 50_000
    logits = p.log().float().expand(seeds * rows, 1, 5).contiguous() + 3.0  # a shift changes nothing
    sampler = SeededCategorical("g", generators(range(seeds), "actions"))
    td = TensorDict({("g", "logits"): logits}, batch_size=[seeds * rows])
    with set_exploration_type(ExplorationType.RANDOM):
        sampler(td)
    action = td["g", "action"].reshape(seeds, rows)
    for k in range(seeds):
        freq = torch.bincount(action[k], minlength=5).double() / rows
        tolerance = 5 * (p * (1 - p) / rows).sqrt()  # 5 binomial standard errors
        assert ((freq - p).abs() <= tolerance).all(), (k, freq.tolist())
    pooled = torch.bincount(action.flatten(), minlength=5).double() / action.numel()
    assert ((pooled - p).abs() <= 5 * (p * (1 - p) / action.numel()).sqrt()).all(), pooled.tolist()
    want = torch.log_softmax(logits, -1).gather(-1, td["g", "action"][..., None])[..., 0]
    torch.testing.assert_close(td["g", "action_log_prob"], want)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        greedy = sampler(TensorDict({("g", "logits"): logits[: seeds * 3]}, batch_size=[seeds * 3]))
    assert (greedy["g", "action"] == 2).all()


def test_an_exact_seed_network_is_plain_linear_layers_bit_for_bit() -> None:
    """Seed 1 of a 3-seed exact SeedMLP computes what ``nn.Linear`` + ``tanh`` layers holding its weights
    compute on its rows alone (``F.linear``'s ``addmm``): the same outputs, input gradients and weight and
    bias gradients, bit for bit, with the other seeds' rows beside it (the reason a batch's seed is its solo
    run). Seed 1's 7 rows start 168 bytes into the batch, unaligned, so the aligned copies are exercised."""
    from magaisil.models import SeedMLP

    torch.manual_seed(3)
    net = SeedMLP(6, 5, 1, [64, 64], seeds=[0, 1, 2], name="test", share=True)
    x = torch.randn(3 * 7, 1, 6)
    x.requires_grad_(True)
    y = net(x)
    (y * torch.linspace(-1.0, 1.0, y.numel()).view_as(y)).sum().backward()

    params = net.mlp.params
    linears = [name for name, m in net.mlp._empty_net.named_children() if isinstance(m, nn.Linear)]
    layers = []
    for name in linears:
        layer = nn.Linear(*reversed(params[name, "weight"].shape[1:]))
        with torch.no_grad():
            layer.weight.copy_(params[name, "weight"][1])
            layer.bias.copy_(params[name, "bias"][1])
        layers.append(layer)
    ref = nn.Sequential(layers[0], nn.Tanh(), layers[1], nn.Tanh(), layers[2])
    rows = x.detach()[7:14, 0].clone().requires_grad_(True)
    out = ref(rows)
    (out * torch.linspace(-1.0, 1.0, y.numel()).view_as(y)[7:14, 0]).sum().backward()
    assert torch.equal(y[7:14, 0], out)
    assert torch.equal(x.grad[7:14, 0], rows.grad)
    for name, layer in zip(linears, layers):
        assert torch.equal(params[name, "weight"].grad[1], layer.weight.grad)
        assert torch.equal(params[name, "bias"].grad[1], layer.bias.grad)
