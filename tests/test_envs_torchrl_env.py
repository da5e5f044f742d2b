"""The TorchRL face: specs, keys, collectors with auto-reset, seeding, devices and config overrides."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector, RandomPolicy
from torchrl.envs.utils import check_env_specs

from magaisil import make_env
from magaisil.envs.core import END_REASONS

GO_STRAIGHT = 2
NOISY = {"disturbance": {"sonar_noise_std": 0.3, "current_noise_std": 0.05}}


def set_actions(td: TensorDict, leader: torch.Tensor, follower: torch.Tensor) -> TensorDict:
    td.set(("leader", "action"), leader)
    td.set(("follower", "action"), follower)
    return td


@pytest.mark.parametrize(("num_envs", "num_followers"), [(1, 1), (4, 1), (2, 2)])
def test_check_env_specs(num_envs: int, num_followers: int) -> None:
    env = make_env(num_envs=num_envs, num_followers=num_followers, seed=0)
    check_env_specs(env, seed=0)


def test_keys_and_shapes() -> None:
    env = make_env(num_envs=3, num_followers=2, seed=0)
    td = env.reset()
    assert td["leader", "observation"].shape == (3, 1, 6)
    assert td["follower", "observation"].shape == (3, 2, 8)
    assert td["leader", "position"].shape == (3, 1, 2) and td["follower", "heading"].shape == (3, 2)
    assert td["done"].shape == td["terminated"].shape == td["truncated"].shape == (3, 1)
    assert td["success"].shape == td["end_reason"].shape == (3, 1)
    assert td["follower", "done"].shape == td["follower", "truncated"].shape == (3, 2, 1)
    assert td["leader", "terminated"].shape == (3, 1, 1) and not td["follower", "done"].any()
    flags = [(g, f) for g in ("leader", "follower") for f in ("done", "terminated", "truncated")]
    assert set(env.done_keys) == {"done", "terminated", "truncated", *flags}
    assert ("follower", "reward") not in env.reward_keys  # opt-in: eval_reward_as_reward
    assert env.group_map == {"leader": ["leader_0"], "follower": ["follower_0", "follower_1"]}
    assert env.end_reasons == END_REASONS
    names = ("turn_left_1", "turn_left_2", "go_straight", "turn_right_1", "turn_right_2")
    assert env.action_names == names and env.action_names[GO_STRAIGHT] == "go_straight"
    assert env.action_spec["leader", "action"].space.n == len(names)
    td = set_actions(td, torch.full((3, 1), GO_STRAIGHT), torch.full((3, 2), GO_STRAIGHT))
    nxt = env.step(td)["next"]
    assert nxt["leader", "eval_reward"].shape == (3, 1, 1)
    assert nxt["follower", "eval_reward"].shape == (3, 2, 1)
    assert nxt["leader", "position"][0, 0].tolist() == [19.5, 0.0]
    assert nxt["follower", "observation"][0, :, 0].tolist() == pytest.approx([17.0, 17.0])
    r_l = 1 - abs(15 / math.sin(math.pi / 3) - 17.3) / 8.65
    assert nxt["leader", "eval_reward"][0, 0, 0].item() == pytest.approx(r_l, abs=1e-5)
    assert not nxt["done"].any()
    # Policy inputs are contiguous: a strided one may take another GEMM path and differ in the last bit.
    assert nxt["leader", "observation"].is_contiguous() and nxt["follower", "observation"].is_contiguous()


def test_done_flags_and_end_reason_through_the_env() -> None:
    env = make_env(num_envs=2, max_steps=2)
    td = env.reset()
    env.core.position = torch.tensor([[[30.0, 0.0], [28.0, 0.0]], [[40.0, 0.0], [20.0, 0.0]]])
    td = set_actions(td, torch.full((2, 1), GO_STRAIGHT), torch.full((2, 1), GO_STRAIGHT))
    nxt = env.step(td)["next"]
    assert [END_REASONS[i] for i in nxt["end_reason"].flatten().tolist()] == ["too_close", "running"]
    assert nxt["terminated"].flatten().tolist() == [True, False]
    assert nxt["done"].flatten().tolist() == [True, False]
    assert nxt["follower", "done"].shape == nxt["follower", "terminated"].shape == (2, 1, 1)
    for group in ("leader", "follower"):  # each group's flags are the root's, for every agent
        assert nxt[group, "done"][:, :, 0].tolist() == [[True], [False]]
        assert nxt[group, "terminated"][:, :, 0].tolist() == [[True], [False]]
        assert not nxt[group, "truncated"].any()
    td = set_actions(env.step_mdp(td), torch.full((2, 1), GO_STRAIGHT), torch.full((2, 1), GO_STRAIGHT))
    nxt = env.step(td)["next"]  # step 2 = max_steps: env 1 is truncated
    assert END_REASONS[nxt["end_reason"][1].item()] == "truncated"
    assert nxt["truncated"][1].item() and not nxt["terminated"][1].item() and nxt["done"][1].item()
    assert nxt["leader", "truncated"][1].item() and nxt["follower", "done"][1].item()
    assert not nxt["follower", "terminated"][1].item()
    assert not nxt["success"].any()


def test_partial_reset_through_reset_key() -> None:
    env = make_env(num_envs=3, seed=0)
    td = env.reset()
    for _ in range(4):
        td = set_actions(td, torch.tensor([[0], [3], [1]]), torch.tensor([[4], [1], [2]]))
        td = env.step_mdp(env.step(td))
    kept = env.core.position[1].clone()
    # TorchRL's contract: the input carries the current data, and "_reset" says which envs start afresh.
    td.set("_reset", torch.tensor([[True], [False], [True]]))
    out = env.reset(td)
    assert out["leader", "position"][0, 0].tolist() == [18.0, 0.0]
    assert out["leader", "position"][2, 0].tolist() == [18.0, 0.0]
    assert torch.equal(out["leader", "position"][1, 0], kept[0])
    assert torch.equal(env.core.position[1], kept)


def test_step_and_maybe_reset_keeps_the_final_state_of_finished_envs() -> None:
    env = make_env(num_envs=2)
    td = env.reset()
    env.core.position = torch.tensor([[[30.0, 0.0], [28.0, 0.0]], [[40.0, 0.0], [20.0, 0.0]]])
    td = set_actions(td, torch.full((2, 1), GO_STRAIGHT), torch.full((2, 1), GO_STRAIGHT))
    out, td_next = env.step_and_maybe_reset(td)
    assert out["next", "done"].flatten().tolist() == [True, False]
    # The finished env's last state stays in the step's data; the next root data starts afresh.
    assert out["next", "leader", "position"][0, 0].tolist() == [31.5, 0.0]
    assert out["next", "follower", "observation"][0, 0, 0].item() == pytest.approx(2.0)
    assert td_next["leader", "position"][0, 0].tolist() == [18.0, 0.0]
    assert td_next["leader", "position"][1, 0].tolist() == [41.5, 0.0]


def test_collector_with_random_policy_and_auto_reset() -> None:
    env = make_env(num_envs=2, max_steps=5, seed=0)
    collector = Collector(env, RandomPolicy(env.full_action_spec), frames_per_batch=24, total_frames=48)
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 2
    data = batches[0]
    assert data.batch_size == (2, 12)
    assert data["leader", "action"].shape == (2, 12, 1)
    assert set(data["leader", "action"].unique().tolist()) <= set(range(5))
    done = data["next", "done"][..., 0]
    assert done.any()
    for b, t in done.nonzero().tolist():
        if t + 1 < data.shape[1]:  # the step after an end starts from the task's start poses
            assert data["leader", "position"][b, t + 1, 0].tolist() == [18.0, 0.0]
            assert data["next", "leader", "position"][b, t, 0].tolist() != [18.0, 0.0]
    steps_per_episode = torch.diff(done[0].nonzero().flatten())
    assert (steps_per_episode <= 5).all()


def rollout(seed: int, steps: int = 30, **overrides: object) -> TensorDict:
    env = make_env(num_envs=2, seed=seed, **NOISY, **overrides)
    gen = torch.Generator().manual_seed(123)
    td = env.reset()
    out = []
    for _ in range(steps):
        td = set_actions(td, torch.randint(5, (2, 1), generator=gen), torch.randint(5, (2, 1), generator=gen))
        step, td = env.step_and_maybe_reset(td)
        out.append(step)
    return torch.stack(out, dim=1)


def test_same_seed_same_rollout_with_noise_on() -> None:
    a, b, c = rollout(seed=5), rollout(seed=5), rollout(seed=6)
    keys = [
        ("next", "leader", "observation"),
        ("next", "follower", "observation"),
        ("next", "leader", "position"),
    ]
    for key in keys:
        assert torch.equal(a[key], b[key])
        assert not torch.equal(a[key], c[key])


def test_set_seed_reseeds_the_noise() -> None:
    env = make_env(seed=1, **NOISY)
    env.set_seed(9)
    first = env.reset()["leader", "observation"]
    env.set_seed(9)
    assert torch.equal(env.reset()["leader", "observation"], first)


def test_cpu_device() -> None:
    env = make_env(num_envs=2, device="cpu")
    td = env.rand_step(env.reset())
    assert td.device == torch.device("cpu") and td["next", "leader", "observation"].device.type == "cpu"


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_device_matches_cpu() -> None:
    cpu, gpu = make_env(num_envs=4, seed=0), make_env(num_envs=4, device="cuda", seed=0)
    td_c, td_g = cpu.reset(), gpu.reset()
    assert td_g["leader", "observation"].device.type == "cuda"
    for _ in range(20):
        act = torch.randint(5, (4, 1)), torch.randint(5, (4, 1))
        td_c = cpu.step_mdp(cpu.step(set_actions(td_c, *act)))
        td_g = gpu.step_mdp(gpu.step(set_actions(td_g, act[0].cuda(), act[1].cuda())))
    torch.testing.assert_close(
        td_g["leader", "position"].cpu(), td_c["leader", "position"], atol=1e-3, rtol=0
    )


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"sonar": {"caster": "bogus"}}, "sonar.caster"),
        ({"bogus": 1}, "bogus"),
        ({"sonar": {"bogus": 1}}, "bogus"),
        ({"dt": -1.0}, "dt"),
        ({"dt": 3.0}, "dt"),  # 4.5 m per step: an AUV could jump through a wall
        ({"num_followers": 0}, "num_followers"),
        ({"sonar.beams": 601}, "sonar.beams"),
        ({"dynamics": {"hull_radius": 0.0}}, "dynamics.hull_radius"),
    ],
)
def test_config_override_validation_names_the_field(overrides: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        make_env(**overrides)


def test_overrides_apply() -> None:
    env = make_env(sonar={"caster": "beams"}, max_steps=7, **{"dynamics.surge_speed": 1.0})
    assert env.cfg.sonar.caster == "beams" and env.cfg.max_steps == 7 and env.cfg.dynamics.surge_speed == 1.0
    td = set_actions(env.reset(), torch.full((1, 1), GO_STRAIGHT), torch.full((1, 1), GO_STRAIGHT))
    assert env.step(td)["next", "leader", "position"][0, 0].tolist() == [19.0, 0.0]
