import numpy as np
import pytest
import torch
from tensordict import TensorDict

from magaisil.data.demofile import write_demo_file
from magaisil.data.demos import DemoStore, DemoStoreError, agent_trajectory_td, demo_paths, trajectory_id
from magaisil.data.episode import AgentTrajectory, Episode

OBS_DIMS = {"leader": 6, "follower": 8}


def traj(agent: str, rewards: list[float], actions: list[int], offset: float = 0.0) -> AgentTrajectory:
    group = agent.split("_")[0]
    t, dim = len(rewards), OBS_DIMS[group]
    return AgentTrajectory(
        agent=agent,
        group=group,
        observations=(np.arange(t * dim, dtype=np.float32).reshape(t, dim) + offset),
        actions=np.asarray(actions, dtype=np.int64),
        eval_rewards=np.asarray(rewards, dtype=np.float32),
        positions=np.zeros((t + 1, 2), np.float32),
        headings=np.zeros(t + 1, np.float32),
        wall_distance=np.full(t, 15.0, np.float32),
    )


def episodes() -> list[Episode]:
    """Leader returns 6 (id 0) and 1 (id 100); follower returns 1 (id 1) and 4 (id 101)."""
    ep0 = Episode(0, "task1", "success", True)
    ep0.agents = {
        "leader_0": traj("leader_0", [1, 2, 3], [0, 1, 2]),
        "follower_0": traj("follower_0", [0, 0, 1], [4, 4, 4]),
    }
    ep1 = Episode(1, "task1", "truncated", False)
    ep1.agents = {
        "leader_0": traj("leader_0", [0.5, 0.5], [3, 3], offset=100.0),
        "follower_0": traj("follower_0", [2, 2], [2, 1], offset=100.0),
    }
    return [ep0, ep1]


@pytest.fixture
def store() -> DemoStore:
    return DemoStore.from_episodes(episodes(), task="task1", expert="suboptimal", obs_dims=OBS_DIMS)


def test_from_episodes_contents_and_returns(store):
    assert store.groups == ["leader", "follower"]
    assert store.size("leader") == 5 and store.size("follower") == 5
    lead = store.data("leader")
    assert lead["observation"].shape == (5, 6) and lead["observation"].dtype == torch.float32
    assert lead["action"].tolist() == [0, 1, 2, 3, 3] and lead["action"].dtype == torch.int64
    assert lead["episode"].tolist() == [0, 0, 0, 100, 100]
    assert lead["step"].tolist() == [0, 1, 2, 0, 1]
    assert lead["eval_reward"].tolist() == [1, 2, 3, 0.5, 0.5]
    assert lead["observation"][3, 0].item() == 100.0
    assert store.data("follower")["episode"].tolist() == [1, 1, 1, 101, 101]
    assert store.mean_episode_return("leader") == pytest.approx((6 + 1) / 2)
    assert store.mean_episode_return("follower") == pytest.approx((1 + 4) / 2)
    assert store.episode_returns("follower") == {1: 1.0, 101: 4.0}
    arrays = store.episode_reward_arrays("leader")
    assert [a.tolist() for a in arrays] == [[1, 2, 3], [0.5, 0.5]]
    assert store.metadata["task"] == "task1" and store.metadata["expert"] == "suboptimal"
    assert store.metadata["obs_dims"] == OBS_DIMS and store.metadata["n_actions"] == 5
    assert store.metadata["num_episodes"] == 2 and store.metadata["format_version"] == 1


def test_from_episodes_rejects_bad_input():
    with pytest.raises(ValueError, match=r"group 'leader'.*allowed groups.*\['follower'\]"):
        DemoStore.from_episodes(episodes(), task="task1", expert="x", obs_dims={"follower": 8})
    with pytest.raises(DemoStoreError, match=r"observation must be \(N, 7\)"):
        DemoStore.from_episodes(episodes(), task="task1", expert="x", obs_dims={"leader": 7, "follower": 8})
    with pytest.raises(ValueError, match="task 'task1', not 'task2'"):
        DemoStore.from_episodes(episodes(), task="task2", expert="x", obs_dims=OBS_DIMS)
    with pytest.raises(DemoStoreError, match=r"action values must lie in \[0, 4\)"):
        DemoStore.from_episodes(episodes(), task="task1", expert="x", obs_dims=OBS_DIMS, n_actions=4)


def test_trajectory_helpers():
    assert trajectory_id(7, 1) == 701
    with pytest.raises(ValueError, match="agent_index"):
        trajectory_id(7, 100)
    td = agent_trajectory_td(traj("leader_0", [1, 2], [0, 4]), 701)
    assert td["episode"].tolist() == [701, 701] and td["step"].tolist() == [0, 1]


def test_save_load_round_trip(store, tmp_path):
    path = store.save(tmp_path / "demos" / "task1.pt")
    assert [p.name for p in path.parent.iterdir()] == ["task1.pt"]  # no temp file left behind
    loaded = DemoStore.load(
        path, expect={"task": "task1", "obs_dims": {"leader": 6, "follower": 8}, "n_actions": 5}
    )
    assert loaded.metadata == store.metadata
    for group in store.groups:
        original, restored = store.data(group), loaded.data(group)
        assert set(restored.keys()) == set(original.keys())
        for key in original.keys():
            assert restored[key].dtype == original[key].dtype
            assert torch.equal(restored[key], original[key])
        assert loaded.episode_returns(group) == store.episode_returns(group)


def test_load_refuses_a_file_whose_contents_are_no_store(store, tmp_path):
    """The file format's checks are tests/test_data_demofile.py's; the store's own come after them."""
    state = store.state_dict()
    state["groups"]["leader"].pop("action")
    path = write_demo_file(tmp_path / "d.pt", state)
    with pytest.raises(DemoStoreError, match=r"d\.pt: invalid contents \(DemoStore group 'leader': keys"):
        DemoStore.load(path)


def test_sample_shapes_dtypes_and_reproducibility(store):
    first = store.sample("leader", 7, generator=torch.Generator().manual_seed(3))
    again = store.sample("leader", 7, generator=torch.Generator().manual_seed(3))
    assert set(first.keys()) == {"observation", "action"}
    assert first["observation"].shape == (7, 6) and first["observation"].dtype == torch.float32
    assert first["action"].shape == (7,) and first["action"].dtype == torch.int64
    assert torch.equal(first["observation"], again["observation"]) and torch.equal(
        first["action"], again["action"]
    )
    rows = {tuple(r) for r in store.data("leader")["observation"].tolist()}
    assert all(tuple(r) in rows for r in first["observation"].tolist())
    draws = store.sample("follower", 2000, generator=torch.Generator().manual_seed(0))
    counts = torch.bincount(draws["action"], minlength=5)  # follower actions 4,4,4,2,1 -> 3/5, 1/5, 1/5
    assert counts[4].item() == pytest.approx(1200, abs=100) and counts[2].item() == pytest.approx(400, abs=70)


def test_sample_pairs_draws_the_rows_sample_draws_and_follows_a_replace(store):
    index = torch.randint(store.size("leader"), (9,), generator=torch.Generator().manual_seed(5))
    obs, act = store.sample_pairs("leader", 9, generator=torch.Generator().manual_seed(5))
    data = store.data("leader")
    assert torch.equal(obs, data["observation"][index]) and torch.equal(act, data["action"][index])
    td = store.sample("leader", 9, generator=torch.Generator().manual_seed(5))
    assert torch.equal(td["observation"], obs) and torch.equal(td["action"], act)
    new = data[:2].clone()
    new["observation"] = torch.full_like(new["observation"], 7.0)
    store.replace("leader", new, store.episode_returns("leader"))
    obs, _ = store.sample_pairs("leader", 5, generator=torch.Generator().manual_seed(0))
    assert torch.equal(obs, torch.full((5, 6), 7.0))
    with pytest.raises(KeyError, match="unknown group 'diver'"):
        store.sample_pairs("diver", 1)


def test_replace_and_mean_return(store):
    new = TensorDict(
        {
            "observation": torch.ones(4, 6),
            "action": torch.tensor([0, 1, 2, 3]),
            "eval_reward": torch.tensor([1.0, 1.0, 2.0, 5.0]),
            "episode": torch.tensor([500, 500, 501, 501]),
            "step": torch.tensor([0, 1, 0, 1]),
        },
        batch_size=[4],
    )
    store.replace("leader", new, {500: 10.0, 501: 20.0, 999: 1000.0})  # 999 is not stored: ignored
    assert store.size("leader") == 4
    assert store.mean_episode_return("leader") == pytest.approx(15.0)
    assert store.episode_returns("leader") == {500: 10.0, 501: 20.0}
    assert [a.tolist() for a in store.episode_reward_arrays("leader")] == [[1, 1], [2, 5]]
    assert store.mean_episode_return("follower") == pytest.approx(2.5)  # untouched
    with pytest.raises(DemoStoreError, match=r"episode_returns lacks the trajectory ids \[501\]"):
        store.replace("leader", new, {500: 1.0})
    with pytest.raises(DemoStoreError, match=r"observation must be \(N, 8\)"):
        store.replace("follower", new, {500: 1.0, 501: 2.0})
    with pytest.raises(KeyError, match="unknown group 'wingman'"):
        store.replace("wingman", new, {})


def test_reward_arrays_come_back_in_step_order_when_rows_are_stored_out_of_order(store):
    shuffled = TensorDict(
        {
            "observation": torch.ones(5, 6),
            "action": torch.tensor([0, 1, 2, 3, 4]),
            "eval_reward": torch.tensor([30.0, 7.0, 10.0, 8.0, 20.0]),
            "episode": torch.tensor([500, 501, 500, 501, 500]),
            "step": torch.tensor([2, 1, 0, 0, 1]),  # episode 500: steps 2, 0, 1; episode 501: 1, 0
        },
        batch_size=[5],
    )
    store.replace("leader", shuffled, {500: 60.0, 501: 15.0})
    assert [a.tolist() for a in store.episode_reward_arrays("leader")] == [[10, 20, 30], [8, 7]]


def test_state_dict_round_trip(store):
    store.replace("follower", store.data("follower")[:3].clone(), {1: 1.0})
    state = store.state_dict()
    fresh = DemoStore.from_episodes(episodes(), task="task1", expert="suboptimal", obs_dims=OBS_DIMS)
    fresh.load_state_dict(state)
    assert fresh.size("follower") == 3 and fresh.mean_episode_return("follower") == pytest.approx(1.0)
    assert torch.equal(fresh.data("leader")["observation"], store.data("leader")["observation"])
    other = DemoStore.from_episodes(
        [Episode(0, "task2", "success", True, episodes()[0].agents)],
        task="task2",
        expert="x",
        obs_dims=OBS_DIMS,
    )
    with pytest.raises(DemoStoreError, match="task is 'task1', expected 'task2'"):
        other.load_state_dict(state)


def test_datasets_record_their_dynamics_and_other_dynamics_are_refused() -> None:
    from magaisil.data.demos import demo_dynamics

    nomoto, _ = demo_paths("task1", "optimal")
    manoeuvring, episodes = demo_paths("task1", "optimal", dynamics="manoeuvring")
    assert nomoto.name == "task1_optimal.pt"  # the six shipped datasets keep their names
    assert (manoeuvring.name, episodes.name) == (
        "task1_optimal_manoeuvring.pt",
        "task1_optimal_manoeuvring_episodes.npz",
    )
    # A file without the field (the shipped Nomoto ones predate it) counts as Nomoto's.
    assert DemoStore.load(nomoto, expect={"dynamics": "nomoto"}).metadata.get("dynamics") is None
    with pytest.raises(DemoStoreError) as err:
        DemoStore.load(nomoto, expect={"dynamics": "manoeuvring"})
    message = str(err.value)
    assert "\n" not in message and "made with nomoto dynamics, this run uses manoeuvring" in message
    assert "demos.dynamics=nomoto" in message
    assert (
        DemoStore.load(manoeuvring, expect={"dynamics": "manoeuvring"}).metadata["dynamics"] == "manoeuvring"
    )
    assert demo_dynamics("manoeuvring", None) == "manoeuvring"  # a run's own model by default ...
    assert demo_dynamics("manoeuvring", "nomoto") == "nomoto"  # ... another only when named (transfer)
