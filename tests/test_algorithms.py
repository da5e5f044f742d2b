"""The algorithms' building blocks against hand computations: GAE on multi-agent keys, the GAIL reward
relabel, PPO and BC updates, IPPO and GASIL, the registry and the paper's per-episode update counts."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDict, TensorDictBase

from magaisil.algorithms import ALGORITHMS, Algorithm, algorithm_class
from magaisil.algorithms.gail import GASIL, MAGAIL
from magaisil.algorithms.pool import OWN_EPISODE_OFFSET
from magaisil.algorithms.seed import SeedSlot
from magaisil.data.demos import DemoStore, demo_paths, trajectory_id
from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.envs.config import env_config
from magaisil.envs.core import FOLLOWER_OBS, LEADER_OBS
from magaisil.envs.geometry import task_from_dict
from magaisil.envs.torchrl_env import FormationEnv
from magaisil.judges.base import Decision, Judge, Offer, make_offers
from magaisil.judges.desk import OfferDesk
from magaisil.train import CONF_DIR

B, T = 2, 5


def make_cfg(*overrides: str) -> DictConfig:
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        return compose("train", overrides=[f"num_envs={B}", *overrides])


def make_algo(
    algo: str = "magail", followers: int = 1, *overrides: str, seeds: tuple[int, ...] | None = None
) -> tuple[Algorithm, FormationEnv]:
    """A real algorithm on a real B-environment world with the Task I sub-optimal demonstrations; ``seeds``:
    a batch of those seeds (B environments each), else one run of the overrides' seed."""
    per_seed = [(f"seed={k}",) for k in seeds] if seeds else [()]
    cfgs = [make_cfg(f"algo={algo}", f"env.num_followers={followers}", *overrides, *s) for s in per_seed]
    task = task_from_dict(OmegaConf.to_container(cfgs[0].task, resolve=True), "task1")
    env_cfg = env_config(OmegaConf.to_container(cfgs[0].env, resolve=True))
    env = FormationEnv(task, env_cfg, num_envs=B * len(cfgs), seed=0)
    stores = [DemoStore.load(demo_paths("task1", "suboptimal")[0], device="cpu") for _ in cfgs]
    return algorithm_class(algo)(cfgs, env, stores, torch.device("cpu")), env


def solo(algo: Algorithm) -> SeedSlot:
    """A solo run's only seed: its store, streams and pool."""
    (slot,) = algo.slots
    return slot


def rollout(algo: Algorithm, env: FormationEnv, steps: int = T) -> TensorDictBase:
    """A [B, steps] batch as the collector makes it (without gradients)."""
    with torch.no_grad():
        return env.rollout(steps, policy=algo.policy, auto_reset=True, break_when_any_done=False)


@pytest.fixture(autouse=True)
def _seed() -> None:
    torch.manual_seed(0)


# --- GAE on multi-agent keys ------------------------------------------------------------------------------
def hand_gae(
    r: np.ndarray,
    v: np.ndarray,
    v_next: np.ndarray,
    done: np.ndarray,
    term: np.ndarray,
    gamma: float,
    lmbda: float,
) -> np.ndarray:
    """GAE of one [T] sequence, written as the textbook recursion."""
    adv = np.zeros_like(r)
    running = 0.0
    for t in reversed(range(len(r))):
        delta = r[t] + gamma * v_next[t] * (1.0 - term[t]) - v[t]
        running = delta + gamma * lmbda * (1.0 - done[t]) * running
        adv[t] = running
    return adv


def values(algo: Algorithm, g: str, obs: torch.Tensor) -> torch.Tensor:
    inner = TensorDict({"observation": obs}, batch_size=obs.shape[:-1])
    td = TensorDict({g: inner}, batch_size=obs.shape[:2])
    with torch.no_grad():
        return algo.critics[g](td).get((g, "state_value"))


@pytest.mark.parametrize("followers", [1, 2])
@pytest.mark.parametrize("lmbda", [1.0, 0.95])
def test_gae_matches_hand_computation_per_group(followers: int, lmbda: float) -> None:
    algo, env = make_algo("ippo", followers, f"algo.ppo.lmbda={lmbda}", "algo.ppo.updates_per_episode=0")
    batch = rollout(algo, env)
    # Env 0 terminates at t=2 (no bootstrap), env 1 is truncated at t=3 (bootstraps, but GAE stops there).
    done = torch.zeros(B, T, 1, dtype=torch.bool)
    term = torch.zeros(B, T, 1, dtype=torch.bool)
    done[0, 2] = term[0, 2] = True
    done[1, 3] = True
    batch.set(("next", "done"), done)
    batch.set(("next", "terminated"), term)
    for g in algo.groups:
        n = algo.n_agents[g]
        reward = torch.arange(B * T * n, dtype=torch.float32).reshape(B, T, n, 1) / 10 - 1.0
        batch.set(("next", g, "reward"), reward)
    assert algo.update_policy(batch, 1.0)[0] == {"ppo/updates": 0.0}
    for g in algo.groups:
        n = algo.n_agents[g]
        assert n == (1 if g == "leader" else followers)
        for key in ("done", "terminated"):
            flag = batch.get(("next", g, key))
            assert flag.shape == (B, T, n, 1)
            assert torch.equal(flag, batch.get(("next", key)).unsqueeze(-2).expand(B, T, n, 1))
        v = values(algo, g, batch.get((g, "observation"))).numpy()
        v_next = values(algo, g, batch.get(("next", g, "observation"))).numpy()
        r = batch.get(("next", g, "reward")).numpy()
        adv, target = batch.get((g, "advantage")), batch.get((g, "value_target"))
        assert adv.shape == target.shape == (B, T, n, 1)
        adv, target = adv[..., 0].numpy(), target[..., 0].numpy()
        r, v, v_next = r[..., 0], v[..., 0], v_next[..., 0]
        d, tm = done[..., 0].float().numpy(), term[..., 0].float().numpy()
        for b in range(B):
            for i in range(n):
                expect = hand_gae(r[b, :, i], v[b, :, i], v_next[b, :, i], d[b], tm[b], 0.99, lmbda)
                np.testing.assert_allclose(adv[b, :, i], expect, rtol=1e-5, atol=1e-5)
                np.testing.assert_allclose(target[b, :, i], expect + v[b, :, i], rtol=1e-5, atol=1e-5)
        # The terminal step of env 0 is r - V(s): no bootstrap from the next observation.
        np.testing.assert_allclose(adv[0, 2], r[0, 2] - v[0, 2], rtol=1e-5, atol=1e-5)
        # The truncated step of env 1 bootstraps from V(s') but nothing after it flows back.
        np.testing.assert_allclose(adv[1, 3], r[1, 3] + 0.99 * v_next[1, 3] - v[1, 3], rtol=1e-5, atol=1e-5)


# --- reward relabels --------------------------------------------------------------------------------------
@pytest.mark.parametrize("followers", [1, 2])
def test_magail_relabel_is_softplus_of_the_discriminator_logit(followers: int) -> None:
    algo, env = make_algo("magail", followers)
    assert isinstance(algo, MAGAIL)
    batch = rollout(algo, env)
    algo.relabel(batch)
    for g in algo.groups:
        n = algo.n_agents[g]
        reward = batch.get(("next", g, "reward"))
        assert reward.shape == (B, T, n, 1)
        obs, act = batch.get((g, "observation")), batch.get((g, "action"))
        features = torch.cat([obs, F.one_hot(act, algo.n_actions).float()], dim=-1)
        with torch.no_grad():
            logits = algo.discriminators[g].module.head(features.reshape(-1, features.shape[-1]))
        expect = F.softplus(logits).reshape(B, T, n, 1)
        torch.testing.assert_close(reward, expect)
        assert (reward >= 0).all()
        assert reward.std() > 0  # a real per-pair reward, not a constant


def test_ippo_relabel_copies_the_evaluation_reward() -> None:
    algo, env = make_algo("ippo", 2)
    batch = rollout(algo, env)
    algo.relabel(batch)
    for g in algo.groups:
        reward = batch.get(("next", g, "reward"))
        assert reward.shape == (B, T, algo.n_agents[g], 1)
        assert torch.equal(reward, batch.get(("next", g, "eval_reward")))


def test_bc_relabel_writes_nothing() -> None:
    algo, env = make_algo("bc")
    batch = rollout(algo, env)
    algo.relabel(batch)
    assert ("next", "leader", "reward") not in batch.keys(include_nested=True)


# --- PPO and BC updates -----------------------------------------------------------------------------------
def ppo_losses(algo: Algorithm, batch: TensorDictBase) -> dict[str, float]:
    flat = batch.reshape(1, -1)  # [seeds, rows], every row real
    flat.set("mask", torch.ones(flat.shape, dtype=torch.bool))
    out = {}
    with torch.no_grad():
        for g in algo.groups:
            loss = algo.ppo_losses[g](flat)
            out[f"objective_{g}"] = float(loss["loss_objective"])
            out[f"critic_{g}"] = float(loss["loss_critic"])
    return out


def test_ppo_update_lowers_the_clipped_loss_and_changes_parameters() -> None:
    algo, env = make_algo("ippo", 1, "algo.ppo.updates_per_episode=0")
    batch = rollout(algo, env, steps=32)
    algo.relabel(batch)
    algo.update_policy(batch, 2.0)  # GAE only: the advantages under the initial critic
    before = ppo_losses(algo, batch)
    params = {k: v.clone() for k, v in algo.actors.state_dict().items()}
    critic_params = {k: v.clone() for k, v in algo.critics.state_dict().items()}
    algo.algo.ppo.updates_per_episode = 9
    metrics = algo.update_policy(batch, 2.0)[0]  # recomputes the same advantages, then 9 x 2 minibatches
    after = ppo_losses(algo, batch)
    assert metrics["ppo/updates"] == 18
    for g in algo.groups:
        # Normalised advantages: the surrogate starts at ~0 (ratio 1) and must fall below it.
        assert abs(before[f"objective_{g}"]) < 1e-5
        assert after[f"objective_{g}"] < before[f"objective_{g}"] - 1e-3
        assert after[f"critic_{g}"] < before[f"critic_{g}"]
    changed = [k for k, v in algo.actors.state_dict().items() if not torch.equal(v, params[k])]
    assert any("leader" in k for k in changed) and any("follower" in k for k in changed)
    assert any(not torch.equal(v, critic_params[k]) for k, v in algo.critics.state_dict().items())
    # The normalizer is fitted on the demonstrations and never trained.
    buffers = {k: v for k, v in algo.actors.state_dict().items() if k.endswith(("mean", "std"))}
    assert buffers and all(torch.equal(v, params[k]) for k, v in buffers.items())


def test_ppo_metrics_are_the_minibatch_means_of_the_losses() -> None:
    """One host sync per update: the reported numbers are still the plain means over the minibatches."""
    algo, env = make_algo("ippo", 1, "algo.ppo.updates_per_episode=2")
    batch = rollout(algo, env, steps=16)
    algo.relabel(batch)
    seen: dict[str, list[float]] = {}
    for g, loss in algo.ppo_losses.items():
        forward = loss.forward

        def recording(td, _g=g, _forward=forward):
            out = _forward(td)
            for k in Algorithm.PPO_METRICS:
                seen.setdefault(f"ppo/{k}_{_g}", []).append(float(out[k].detach()))
            return out

        loss.forward = recording  # type: ignore[method-assign]
    metrics = algo.update_policy(batch, 3.0)[0]
    assert metrics["ppo/updates"] == 6.0
    assert sorted(seen) == sorted(k for k in metrics if k != "ppo/updates")
    for k, values in seen.items():
        assert len(values) == 6 and metrics[k] == pytest.approx(float(np.mean(values)), rel=1e-6, abs=1e-9), k
        assert isinstance(metrics[k], float)
    assert len({round(v, 6) for v in seen["ppo/loss_critic_leader"]}) > 1  # a mean of distinct numbers


def test_only_the_pool_algorithms_take_judged_trajectories() -> None:
    assert sorted(n for n, cls in ALGORITHMS.items() if cls.uses_judge) == ["filtered_bc", "magaisil"]
    algo, _ = make_algo("ippo")
    offer = make_offers(episode(0, 1.0, 1.0), solo(algo).store, 0)[0]
    with pytest.raises(NotImplementedError, match="takes no judged trajectories"):
        solo(algo).pool.accept(offer, 0)
    shipped = episode(99, 10.0, 10.0)
    assert solo(algo).pool.reference_episode(shipped) is shipped
    assert solo(algo).pool.state_dict() == {} and algo.on_episodes([episode(1, 1.0, 1.0)], solo(algo)) == {}


def demo_cross_entropy(algo: Algorithm, n: int = 2048) -> dict[str, float]:
    """Cross-entropy of each group's actor on a fixed demonstration sample (its own generator)."""
    gen = torch.Generator().manual_seed(123)
    out = {}
    with torch.no_grad():
        for g in algo.groups:
            demo = solo(algo).store.sample(g, n, gen)
            k = algo.n_agents[g]
            obs = demo.get("observation")[:, None].expand(-1, k, -1)
            td = TensorDict({g: TensorDict({"observation": obs}, batch_size=[n, k])}, batch_size=[n])
            target = demo.get("action")[:, None].expand(-1, k)
            out[g] = float(-algo.actors[g].get_dist(td).log_prob(target).mean())
    return out


def test_bc_lowers_cross_entropy_on_the_demonstrations() -> None:
    algo, _ = make_algo("bc")
    before = demo_cross_entropy(algo)
    metrics = algo.update_policy(None, 3.0)[0]  # type: ignore[arg-type]  # BC reads no rollout
    after = demo_cross_entropy(algo)
    assert set(metrics) == {"bc/loss_leader", "bc/loss_follower"}
    for g in algo.groups:
        assert before[g] > 1.4  # about log(5) = 1.61 for a fresh policy
        assert after[g] < before[g] - 0.2


def test_bc_loss_is_the_actors_categorical_nll_on_the_drawn_sample() -> None:
    """BC goes straight through the logits network; its loss must be the actor's own -log pi(a|o)."""
    algo, _ = make_algo("magail", 2)
    actors_before = copy.deepcopy(algo.actors)
    state = solo(algo).sample_generator.get_state()
    metrics = algo.behaviour_cloning(1)[0]
    gen = torch.Generator()
    gen.set_state(state)
    for g in algo.groups:  # the same draws, in the same order, as behaviour_cloning made them
        demo = solo(algo).store.sample(g, algo.algo.bc_batch_size, gen)
        k = algo.n_agents[g]
        obs = demo.get("observation")[:, None].expand(-1, k, -1)
        inner = TensorDict({"observation": obs}, batch_size=[len(demo), k])
        td = TensorDict({g: inner}, batch_size=[len(demo)])
        with torch.no_grad():
            dist = actors_before[g].get_dist(td)
            nll = -dist.log_prob(demo.get("action")[:, None].expand(-1, k)).mean()
        assert metrics[f"bc/loss_{g}"] == pytest.approx(float(nll), rel=1e-5)
        assert 0.1 < float(nll) < 3.0


def test_warm_start_runs_behaviour_cloning_only_when_asked() -> None:
    algo, _ = make_algo("magail", 1, "algo.bc_warmstart_steps=0")
    assert algo.warm_start()[0] == {}
    algo, _ = make_algo("magail", 1, "algo.bc_warmstart_steps=20")
    before = demo_cross_entropy(algo)
    assert set(algo.warm_start()[0]) == {"warmstart/loss_leader", "warmstart/loss_follower"}
    assert all(demo_cross_entropy(algo)[g] < before[g] for g in algo.groups)


# --- GASIL ------------------------------------------------------------------------------------------------
def agent_traj(name: str, group: str, length: int, reward: float, obs_value: float) -> AgentTrajectory:
    dim = LEADER_OBS if group == "leader" else FOLLOWER_OBS
    return AgentTrajectory(
        agent=name,
        group=group,
        observations=np.full((length, dim), obs_value, dtype=np.float32),
        actions=np.arange(length, dtype=np.int64) % 5,
        eval_rewards=np.full(length, reward, dtype=np.float32),
        positions=np.zeros((length + 1, 2), np.float32),
        headings=np.zeros(length + 1, np.float32),
        wall_distance=np.full(length, 10.0, np.float32),
        leader_distance=None if group == "leader" else np.full(length, 18.0, np.float32),
        heading_deviation=None if group == "leader" else np.zeros(length, np.float32),
    )


def episode(number: int, leader_return: float, follower_return: float, length: int = 4) -> Episode:
    return Episode(
        episode=number,
        task="task1",
        end_reason="success",
        success=True,
        agents={
            "leader_0": agent_traj("leader_0", "leader", length, leader_return / length, float(number)),
            "follower_0": agent_traj(
                "follower_0", "follower", length, follower_return / length, float(number)
            ),
        },
    )


def test_gasil_keeps_the_top_k_by_return_and_replaces_the_store() -> None:
    algo, _ = make_algo("gasil", 1, "algo.top_k=3", "algo.bc_on_swap_steps=2")
    assert isinstance(algo, GASIL)
    slot = solo(algo)
    store, top = slot.store, slot.pool.top
    demo = {g: sorted(store.episode_returns(g).items(), key=lambda kv: -kv[1]) for g in algo.groups}
    assert all(len(d) >= 3 for d in demo.values())
    for g in algo.groups:  # seeded with the 3 best demonstrations
        assert [e[0] for e in top[g]] == pytest.approx([r for _, r in demo[g][:3]])

    metrics = algo.on_episodes([episode(0, 1e4, -1e4), episode(1, 5e3, 2e4, length=6)], slot)
    assert metrics["gasil/refreshes"] == 2
    assert {"bc_on_swap/loss_leader", "bc_on_swap/loss_follower"} <= set(metrics)  # imitation refresh
    tid = {(ep, i): trajectory_id(OWN_EPISODE_OFFSET + ep, i) for ep in (0, 1, 2) for i in (0, 1)}
    leader = store.episode_returns("leader")
    follower = store.episode_returns("follower")
    assert leader == pytest.approx({tid[0, 0]: 1e4, tid[1, 0]: 5e3, **dict(demo["leader"][:1])})
    assert follower == pytest.approx({tid[1, 1]: 2e4, **dict(demo["follower"][:2])})
    assert store.mean_episode_return("leader") == pytest.approx((1e4 + 5e3 + demo["leader"][0][1]) / 3)
    assert metrics["demos/mean_return_leader"] == pytest.approx(store.mean_episode_return("leader"))
    # The store holds exactly the kept trajectories, own ones with their own observations.
    data = store.data("leader")
    own = data[data.get("episode") == tid[0, 0]]
    assert own.shape[0] == 4 and torch.equal(own.get("observation"), torch.zeros(4, LEADER_OBS))
    assert torch.equal(own.get("step"), torch.arange(4))
    assert store.size("leader") == 4 + 6 + int((data.get("episode") == demo["leader"][0][0]).sum())

    snapshot = {g: store.data(g).clone() for g in algo.groups}
    metrics = algo.on_episodes([episode(2, -1e5, -1e5)], slot)  # worse than everything kept: no refresh
    assert metrics["gasil/refreshes"] == 2 and "bc_on_swap/loss_leader" not in metrics
    assert all(
        torch.equal(store.data(g).get("observation"), snapshot[g].get("observation")) for g in algo.groups
    )


def test_gasil_state_round_trips() -> None:
    algo, _ = make_algo("gasil", 1, "algo.top_k=2", "algo.bc_on_swap_steps=0")
    algo.on_episodes([episode(0, 1e4, 1e4)], solo(algo))
    state = algo.seed_state_dict(0)
    fresh, _ = make_algo("gasil", 1, "algo.top_k=2", "algo.bc_on_swap_steps=0")
    fresh.load_seed_state_dict(0, state)
    ours, theirs = solo(algo).pool.top, solo(fresh).pool.top
    for g in algo.groups:
        assert [(r, i) for r, i, _ in theirs[g]] == [(r, i) for r, i, _ in ours[g]]
        assert all(
            torch.equal(a.get("observation"), b.get("observation"))
            for (_, _, a), (_, _, b) in zip(theirs[g], ours[g])
        )


# --- MAGAISIL: what the trainer's plots compare against ---------------------------------------------------
class AcceptAll(Judge):
    """A trainer who accepts every trajectory at once."""

    def offer(self, offers: list[Offer]) -> None:
        with self._lock:
            self._ready += [
                Decision(o.offer_id, o.episode, o.agent, o.group, True, "simulated") for o in offers
            ]


def test_magaisil_plots_against_the_best_trajectory_of_the_current_demonstrations() -> None:
    """Capacity 8, 4-step trajectories: every second accepted trajectory of a group swaps the store."""
    overrides = ("algo.pool_capacity=8", "algo.bc_on_swap_steps=0")
    algo, _ = make_algo("magaisil", 1, *overrides)
    pool = solo(algo).pool
    desk = OfferDesk(AcceptAll(), solo(algo).store)

    def judged(episodes: list[Episode]) -> None:  # as the training loop: the desk, then the algorithm
        desk.exchange(episodes, pool.accept)
        algo.on_episodes(episodes, solo(algo))

    shipped = episode(99, 10.0, 10.0)
    assert pool.reference_episode(shipped) is shipped and pool.reference_episode(None) is None
    judged([episode(1, 80.0, 20.0), episode(2, 40.0, 30.0)])  # one swap per group
    assert len(pool.swaps) == 2 and pool.swap_episodes("leader") == [2]
    judged([episode(3, 500.0, 500.0)])  # in the next pool, not in the store: not the reference
    ref = pool.reference_episode(shipped)
    assert list(ref.agents) == ["leader_0", "follower_0"]
    assert ref.agents["leader_0"].eval_return == pytest.approx(80.0)  # episode 1's leader
    assert ref.agents["follower_0"].eval_return == pytest.approx(30.0)  # episode 2's follower
    assert ref.agents["follower_0"].agent == "follower_0" and ref.agents["leader_0"].group == "leader"
    judged([episode(4, 60.0, 60.0)])  # fills the pool again: episode 3's trajectories win
    ref = pool.reference_episode(shipped)
    assert [ref.agents[a].eval_return for a in ("leader_0", "follower_0")] == pytest.approx([500.0, 500.0])
    fresh, _ = make_algo("magaisil", 1, *overrides)
    fresh.load_seed_state_dict(0, algo.seed_state_dict(0))
    again = solo(fresh).pool.reference_episode(shipped)
    assert [again.agents[a].eval_return for a in ("leader_0", "follower_0")] == pytest.approx([500.0, 500.0])


# --- registry and update counts ---------------------------------------------------------------------------
def test_registry_knows_every_algorithm_and_rejects_an_unknown_name() -> None:
    assert sorted(ALGORITHMS) == ["bc", "filtered_bc", "gasil", "ippo", "magail", "magaisil"]
    assert all(algorithm_class(name).name == name for name in ALGORITHMS)
    with pytest.raises(
        ValueError,
        match=r"algo.name must be one of \['bc', 'filtered_bc', 'gasil', 'ippo', 'magail', "
        r"'magaisil'\], got 'sac'",
    ):
        algorithm_class("sac")


def count_steps(optimizer: torch.optim.Optimizer) -> list[int]:
    """Count ``optimizer.step`` calls from now on; the count is read as ``[0]`` of the returned list."""
    steps, step = [0], optimizer.step

    def counting_step(*args, **kwargs):
        steps[0] += 1
        return step(*args, **kwargs)

    optimizer.step = counting_step  # type: ignore[method-assign]
    return steps


def spy_outputs(loss: torch.nn.Module, key: str) -> list[float]:
    """Record ``loss(td)[key]`` of every call from now on."""
    seen, forward = [], loss.forward

    def recording_forward(td):
        out = forward(td)
        seen.append(float(out[key]))
        return out

    loss.forward = recording_forward  # type: ignore[method-assign]
    return seen


@pytest.mark.parametrize("episodes_worth", [0.2, 1.0, 2.4, 6.0])
def test_update_counts_follow_the_paper_ratio_per_episode(episodes_worth: float) -> None:
    """3 discriminator and 9 PPO steps per episode's worth of data (at least one of each per batch)."""
    algo, env = make_algo("magail", 1, "algo.discriminator.batch_size=16")
    assert isinstance(algo, MAGAIL)
    batch = rollout(algo, env)  # B * T = 10 frames: 6 episodes' worth means minibatches under 2 frames
    steps = count_steps(algo.disc_optimizer)
    seen = spy_outputs(algo.gail_losses["leader"], "accuracy_agent")
    disc_metrics = algo.update_reward_model(batch, episodes_worth)[0]
    assert steps[0] == max(1, round(3 * episodes_worth))
    assert (
        disc_metrics["disc/accuracy_agent_leader"] == pytest.approx(np.mean(seen)) and len(seen) == steps[0]
    )
    algo.relabel(batch)
    metrics = algo.update_policy(batch, episodes_worth)[0]
    assert metrics["ppo/updates"] == 9 * max(1, round(episodes_worth))
    assert np.isfinite([v for v in metrics.values()]).all()


def test_bc_update_count_matches_ppo_steps_per_episode() -> None:
    algo, _ = make_algo("bc")
    steps = count_steps(algo.bc_optimizer)
    algo.update_policy(None, 1.3)  # type: ignore[arg-type]
    assert steps[0] == round(9 * 1.3)


# the faithful method clones no behaviour; filtered BC uses neither PPO nor a discriminator
def one_swap(algo: Algorithm) -> dict[str, float]:
    """Accept enough leader trajectories that the pool swaps into the store, then let the batch end."""
    metrics: dict[str, float] = {}
    n = 0
    slot = solo(algo)
    while not slot.pool.swaps:
        offer = make_offers(episode(1000 + n, 400.0, 400.0, length=50), slot.store, 2 * n)[0]
        metrics |= slot.pool.accept(offer, 0)
        n += 1
    return metrics | algo.on_episodes([], slot)


@pytest.mark.parametrize("name", ["magail", "magaisil", "gasil"])
def test_the_faithful_configuration_runs_no_behaviour_cloning(name: str) -> None:
    algo, env = make_algo(name, 1, "algo.pool_capacity=100" if name == "magaisil" else "seed=0")
    bc_steps = count_steps(algo.bc_optimizer)
    assert algo.warm_start()[0] == {}
    batch = rollout(algo, env)
    algo.update_reward_model(batch, 2.0)
    algo.relabel(batch)
    algo.update_policy(batch, 2.0)
    if name == "magaisil":
        one_swap(algo)
    else:
        algo.on_episodes([episode(5000, 400.0, 400.0)], solo(algo))
    assert bc_steps[0] == 0


def test_the_bc_assist_variant_does_clone_on_warm_start_and_swap() -> None:
    algo, _ = make_algo(
        "magaisil",
        1,
        "+variant=bc_assist",
        "algo.pool_capacity=100",
        "algo.bc_warmstart_steps=7",
        "algo.bc_on_swap_steps=3",
    )
    bc_steps = count_steps(algo.bc_optimizer)
    algo.warm_start()
    assert bc_steps[0] == 7
    one_swap(algo)
    assert bc_steps[0] == 7 + 3
    for _ in range(2):  # the later batches without a swap: no refresh (once per swap)
        assert not any(k.startswith("bc_on_swap") for k in algo.on_episodes([], solo(algo)))
    assert bc_steps[0] == 7 + 3


def test_the_discriminator_step_includes_the_gradient_penalty_when_it_is_on() -> None:
    """Same world, same initial weights, same samples: with the penalty on, the steps (and so the weights)
    differ from those without it; the only difference is the penalty's gradient."""
    weights = {}
    for gp in (0.0, 10.0):
        torch.manual_seed(0)
        algo, env = make_algo("magail", 1, f"algo.discriminator.gradient_penalty={gp}")
        batch = rollout(algo, env)
        assert {loss.gradient_penalty for loss in algo.gail_losses.values()} == {gp}
        algo.update_reward_model(batch, 1.0)
        weights[gp] = torch.cat([p.detach().flatten() for p in algo.discriminators.parameters()])
    assert not torch.allclose(weights[0.0], weights[10.0])


def test_filtered_bc_never_calls_ppo_or_a_discriminator(monkeypatch: pytest.MonkeyPatch) -> None:
    from magaisil.objectives import GAILDiscriminatorLoss, SeedPPOLoss

    def forbidden(*args, **kwargs):
        raise AssertionError("filtered BC must not call PPO or a discriminator")

    # The losses every PPO and GAIL update goes through; the guard is live: IPPO's update trips it.
    monkeypatch.setattr(SeedPPOLoss, "forward", forbidden)
    monkeypatch.setattr(GAILDiscriminatorLoss, "forward", forbidden)
    monkeypatch.setattr(GAILDiscriminatorLoss, "reward", forbidden)
    ippo, ippo_env = make_algo("ippo", 1)
    ippo_batch = rollout(ippo, ippo_env)
    ippo.relabel(ippo_batch)
    with pytest.raises(AssertionError, match="must not call PPO"):
        ippo.update_policy(ippo_batch, 1.0)
    algo, env = make_algo("filtered_bc", 1, "algo.pool_capacity=100")
    assert not algo.uses_ppo and not algo.ppo_losses and not hasattr(algo, "discriminators")
    assert not hasattr(algo, "policy_optimizer")
    bc_steps = count_steps(algo.bc_optimizer)
    batch = rollout(algo, env)
    assert algo.update_reward_model(batch, 2.0)[0] == {}
    algo.relabel(batch)
    assert ("next", "leader", "reward") not in batch.keys(include_nested=True)  # no learning reward
    metrics = algo.update_policy(batch, 2.0)[0]
    assert bc_steps[0] == 2 * algo.algo.updates_per_episode == 18
    assert set(metrics) == {"bc/loss_leader", "bc/loss_follower"}
    swap = one_swap(algo)
    assert swap["pool/swaps"] == 1.0 and solo(algo).store.mean_episode_return("leader") > 300
    state = algo.seed_state_dict(0)
    assert "discriminators" not in state and state["policy_optimizer"] is None
