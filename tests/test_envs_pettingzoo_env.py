"""The PettingZoo face: API and seed tests, observations, rewards, infos at the end, rendering."""

from __future__ import annotations

import collections
import math
import os
import warnings

import numpy as np
import pytest
import torch
from pettingzoo.test import parallel_api_test, parallel_seed_test

from magaisil import make_env, make_parallel_env
from magaisil.envs.core import END_REASONS

GO_STRAIGHT = 2
SAFE = 15 / math.sin(math.radians(60))


def test_parallel_api_test() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # e.g. a Box built from float64 bounds warns; the env should not
        parallel_api_test(make_parallel_env(), num_cycles=200)
        parallel_api_test(make_parallel_env("task2", num_followers=2), num_cycles=100)


def test_parallel_seed_test_with_noise() -> None:
    noisy = {"sonar_noise_std": 0.3, "current_noise_std": 0.05}
    parallel_seed_test(lambda: make_parallel_env(disturbance=noisy), num_cycles=50)


def test_seeded_noise_is_reproducible_over_an_episode() -> None:
    def episode(seed: int) -> list[np.ndarray]:
        env = make_parallel_env(disturbance={"sonar_noise_std": 0.3})
        obs, _ = env.reset(seed=seed)
        out = [obs["follower_0"]]
        for _ in range(20):
            obs, *_ = env.step({a: GO_STRAIGHT for a in env.agents})
            out.append(obs["follower_0"])
        return out

    a, b, c = episode(3), episode(3), episode(4)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_reset_observations_and_spaces() -> None:
    env = make_parallel_env(num_followers=2)
    obs, infos = env.reset(seed=0)
    assert env.agents == ["leader_0", "follower_0", "follower_1"] == env.possible_agents
    assert infos == {a: {} for a in env.agents}
    assert obs["leader_0"].shape == (6,) and obs["follower_0"].shape == (8,)
    assert obs["leader_0"].dtype == np.float32
    assert obs["leader_0"][0] == pytest.approx(SAFE, abs=1e-4)
    assert obs["follower_1"][:2].tolist() == pytest.approx([17.0, 0.0])
    for agent in env.agents:
        assert env.observation_space(agent).contains(obs[agent])
        assert env.action_space(agent).n == len(env.action_names) == 5
    assert env.action_names[2] == "go_straight" and "go_straight" in type(env).action_space.__doc__
    np.testing.assert_allclose(env.state(), [18, 0, 0, 1, 0, 0, -16, 0, 0])


def test_step_rewards_and_episode_end() -> None:
    env = make_parallel_env(max_steps=3)
    env.reset(seed=0)
    obs, rewards, terms, truncs, infos = env.step({"leader_0": GO_STRAIGHT, "follower_0": GO_STRAIGHT})
    r_l = 1 - abs(SAFE - 17.3) / 8.65
    r_f = 0.5 * (1 - 1 / 15) + 0.5 * r_l  # g_F = 17, a_F = 0
    assert rewards == pytest.approx({"leader_0": r_l, "follower_0": r_f}, abs=1e-5)
    assert isinstance(rewards["leader_0"], float)
    assert terms == {"leader_0": False, "follower_0": False} and truncs == terms
    assert infos == {"leader_0": {}, "follower_0": {}}
    for _ in range(2):
        obs, rewards, terms, truncs, infos = env.step({a: GO_STRAIGHT for a in env.agents})
    assert truncs == {"leader_0": True, "follower_0": True} and not any(terms.values())
    assert infos["leader_0"] == {"end_reason": "truncated", "success": False}
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({"leader_0": GO_STRAIGHT, "follower_0": GO_STRAIGHT})


def test_observations_are_not_overwritten_by_later_steps() -> None:
    env = make_parallel_env()
    obs, _ = env.reset(seed=0)
    first = {a: o.copy() for a, o in obs.items()}
    for _ in range(5):
        env.step({a: 1 for a in env.agents})
    env.reset()
    assert all(np.array_equal(obs[a], first[a]) for a in first)


def test_missing_actions_are_named() -> None:
    env = make_parallel_env()
    env.reset()
    with pytest.raises(ValueError, match="follower_0"):
        env.step({"leader_0": GO_STRAIGHT})


def test_render_rgb_array() -> None:
    env = make_parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    env.step({a: GO_STRAIGHT for a in env.agents})
    assert env.render().shape == frame.shape
    assert make_parallel_env().render() is None
    with pytest.raises(ValueError, match="render_mode"):
        make_parallel_env(render_mode="human")


def test_cpu_device() -> None:
    env = make_parallel_env(device="cpu")
    obs, _ = env.reset()
    assert env.core.position.device.type == "cpu" and isinstance(obs["leader_0"], np.ndarray)


def test_render_shows_the_course_for_the_manoeuvring_model() -> None:
    env = make_parallel_env(render_mode="rgb_array", dynamics="manoeuvring")
    env.reset(seed=0)
    assert env.core.dynamics.has_sideslip and not make_parallel_env().core.dynamics.has_sideslip
    for _ in range(5):
        env.step({a: 4 for a in env.agents})
    frame = env.render()
    assert frame.shape == (360, 480, 3) and frame.dtype == np.uint8


CORE_STATE = (
    "position",
    "heading",
    "yaw_rate",
    "steps",
    "sonar_readings",
    "leader_distance",
    "heading_deviation",
)
# Free-running, compiled and eager kernels round differently and a pose's rounding grows along an episode
# (a sonar beam grazing a wall amplifies it). Worst gaps to the batched core over 10,000 random steps with
# resets on an AVX2 EPYC: Nomoto fast=True 3.1e-4 (observations), 3.6e-5 (rewards), 4.0e-5 m (positions),
# 303 episodes; the manoeuvring model's pointwise formulation (what fast=True compiles), even eager,
# 3.8e-4, 3.9e-6, 4.4e-5 m, 903 episodes. These bounds are ~5x that; a wrong kernel is off by metres.
DRIFT_OBS, DRIFT_REWARD = 2e-3, 2e-4


def copy_env(src, dst, env: int) -> None:
    """Put environment ``env`` of the core ``src`` into the batch-1 core ``dst`` (its whole state)."""
    for name in CORE_STATE:
        setattr(dst, name, getattr(src, name)[env : env + 1].clone())
    if hasattr(src.dynamics, "motion"):  # the manoeuvring model's own state, [3, B, A]
        dst.dynamics.motion = src.dynamics.motion[:, env : env + 1].clone()


def run_against_the_batched_core(
    fast, batched, steps: int, synced: bool, seed: int = 0
) -> collections.Counter:
    """Step ``fast`` (one formation) and env 1 of ``batched`` (a 3-env core; envs 0 and 2 get other actions)
    with the same random actions for ``steps`` steps, resetting env 1 with ``fast``; returns the end reasons
    of the episodes. ``synced``: each step starts ``fast`` from env 1's state, so one step of each kernel
    is compared, to 1e-5; else both run free and the floats agree within the measured drift. End reasons,
    and so episode lengths, agree exactly either way."""
    fast.reset(seed=0)
    batched.reset()
    tol = dict(rtol=1e-5, atol=1e-5) if synced else dict(rtol=0, atol=DRIFT_OBS)
    rtol = dict(rtol=1e-5, atol=1e-5) if synced else dict(rtol=0, atol=DRIFT_REWARD)
    rng = np.random.default_rng(seed)
    ends: collections.Counter = collections.Counter()
    for _ in range(steps):
        if synced:
            copy_env(batched, fast.core, 1)
        a = rng.integers(5, size=2)
        obs, rewards, _, _, infos = fast.step(dict(zip(fast.possible_agents, a.tolist())))
        out = batched.step(torch.as_tensor(np.stack([rng.integers(5, size=2), a, a]), dtype=torch.int64))
        np.testing.assert_allclose(obs["leader_0"], out.leader_obs[1, 0].numpy(), **tol)
        np.testing.assert_allclose(obs["follower_0"], out.follower_obs[1, 0].numpy(), **tol)
        np.testing.assert_allclose(list(rewards.values()), out.eval_reward[1].numpy(), **rtol)
        reason = infos["leader_0"].get("end_reason", "running")
        assert reason == END_REASONS[int(out.end_reason[1])]
        if not fast.agents:
            ends[reason] += 1
            fast.reset()
            batched.reset(torch.tensor([False, True, False]))
    return ends


@pytest.mark.numerics
@pytest.mark.parametrize("dynamics", ["nomoto", "manoeuvring"])
def test_fast_batch_one_path_gives_the_batched_cores_numbers(dynamics: str) -> None:
    # fast=True compiles the core step for batch 1; under every CPU capability (make test reruns this under
    # ATEN_CPU_CAPABILITY=avx2 and =default) it must give the batched core's steps and episodes, over
    # random episodes with resets (max_steps short enough that time limits end some: random rudders end
    # a manoeuvring episode sooner). ~30-40 s per model on a cold torch.compile cache, a few seconds
    # warm; the steps take a few seconds.
    max_steps = {"nomoto": 30, "manoeuvring": 12}[dynamics]
    fast = make_parallel_env(dynamics=dynamics, fast=True, max_steps=max_steps)
    batched = make_env("task1", num_envs=3, dynamics=dynamics, max_steps=max_steps).core
    for synced in (True, False):
        ends = run_against_the_batched_core(fast, batched, steps=800, synced=synced)
        assert sum(ends.values()) >= 15 and ends["truncated"] > 0 and len(ends) >= 2, ends
    assert fast.compiled  # it ran compiled, not the eager fallback


@pytest.mark.numerics
@pytest.mark.slow
@pytest.mark.skipif(
    os.environ.get("MAGAISIL_SLOW_TESTS") != "1",
    reason="slow (~1-3 min per model on 2 cores): set MAGAISIL_SLOW_TESTS=1 to run it",
)
@pytest.mark.parametrize("dynamics", ["nomoto", "manoeuvring"])
def test_fast_path_matches_the_batched_core_over_10000_random_steps(dynamics: str) -> None:
    fast = make_parallel_env(dynamics=dynamics, fast=True)
    batched = make_env("task1", num_envs=3, dynamics=dynamics).core
    ends = run_against_the_batched_core(fast, batched, steps=10_000, synced=False, seed=1)
    assert fast.compiled and sum(ends.values()) >= 100, ends


class _Inductor:
    """What a failing torch.compile hands back: a callable that breaks the core's state, then raises (as a
    kernel that fails half-way would leave it), so the fallback must restore it."""

    def __init__(self, step) -> None:
        self.core = step.__self__

    def __call__(self, action: torch.Tensor):
        self.core.position = self.core.position + 100.0
        self.core.dynamics.heading_garbage = True
        self.core._randn(3)  # advances the noise stream
        raise RuntimeError("InductorError: CppCompileError: C++ compile error\n(long compiler log)")


@pytest.mark.parametrize("failure", ["first_call", "compile"])
def test_fast_falls_back_to_the_eager_step_with_one_warning(failure: str, monkeypatch) -> None:
    if failure == "compile":

        def unavailable(*args, **kwargs):
            raise RuntimeError("torch.compile is not supported on this Python")

        monkeypatch.setattr(torch, "compile", unavailable)
    else:
        monkeypatch.setattr(torch, "compile", lambda step, **kwargs: _Inductor(step))
    eager = make_parallel_env(dynamics="manoeuvring", disturbance={"sonar_noise_std": 0.3})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fast = make_parallel_env(dynamics="manoeuvring", disturbance={"sonar_noise_std": 0.3}, fast=True)
        assert fast.compiled == (failure == "first_call")  # a lazy compile has not failed yet
        runs = [env.reset(seed=5)[0] for env in (eager, fast)]
        rng = np.random.default_rng(0)
        for _ in range(40):
            actions = dict(zip(eager.possible_agents, rng.integers(5, size=2).tolist()))
            steps = [env.step(actions) for env in (eager, fast)]
            for a, b in zip(*steps):
                assert a.keys() == b.keys()
                assert all(np.array_equal(a[k], b[k]) for k in a)  # the same eager step: bit for bit
            if not eager.agents:
                runs = [env.reset()[0] for env in (eager, fast)]
    assert all(np.array_equal(runs[0][k], runs[1][k]) for k in runs[0])
    ours = [w for w in caught if "fast=True" in str(w.message)]
    assert len(ours) == 1 and ours[0].category is RuntimeWarning
    message = str(ours[0].message)
    assert "\n" not in message and "eager" in message and "RuntimeError" in message
    assert not fast.compiled and not fast.core.dynamics.pointwise
    assert not hasattr(fast.core.dynamics, "heading_garbage")
