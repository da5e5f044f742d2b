import pytest
import torch
from tensordict import TensorDict

from magaisil.data.demos import DemoStore
from magaisil.selfimitation import SelfImitationPool, SwapEvent

OBS_DIMS = {"leader": 2, "follower": 3}


def piece(group: str, traj_id: int, length: int, reward: float = 1.0) -> TensorDict:
    return TensorDict(
        {
            "observation": torch.full((length, OBS_DIMS[group]), float(traj_id)),
            "action": torch.arange(length) % 5,
            "eval_reward": torch.full((length,), reward),
            "episode": torch.full((length,), traj_id),
            "step": torch.arange(length),
        },
        batch_size=[length],
    )


def make_store() -> DemoStore:
    """Demonstrations: leader id 0 (return 2), follower id 1 (return 3)."""
    metadata = {
        "task": "task1",
        "expert": "suboptimal",
        "obs_dims": OBS_DIMS,
        "n_actions": 5,
        "format_version": 1,
        "num_episodes": 1,
        "created": "2026-01-01T00:00:00+00:00",
    }
    contents = {"leader": piece("leader", 0, 4), "follower": piece("follower", 1, 4)}
    return DemoStore(contents, {"leader": {0: 2.0}, "follower": {1: 3.0}}, metadata)


def test_fill_to_exact_capacity_swaps_once():
    store = make_store()
    pool = SelfImitationPool(store, capacity=6)
    assert pool.add("leader", piece("leader", 100, 6), 10.0, episode=1) == [
        SwapEvent("leader", 1, 6, old_mean_return=2.0, new_mean_return=10.0)
    ]
    assert pool.fill("leader") == 0 and store.size("leader") == 6
    assert store.data("leader")["episode"].tolist() == [100] * 6
    assert pool.swaps == [SwapEvent("leader", 1, 6, 2.0, 10.0)]


def test_overflow_carries_over_and_every_swap_has_capacity_pairs():
    store = make_store()
    pool = SelfImitationPool(store, capacity=5)
    first = piece("leader", 100, 3)
    assert pool.add("leader", first, 10.0, episode=1) == []
    assert pool.fill("leader") == 3 and store.size("leader") == 4  # store untouched until full
    first["observation"].fill_(-1.0)  # the pool holds its own copy
    events = pool.add("leader", piece("leader", 200, 4), 20.0, episode=2)
    # 2 of id 200's 4 pairs complete the pool: the swap holds ids 100 (10) and 200 (20), mean 15
    assert events == [SwapEvent("leader", 2, 5, 2.0, 15.0)]
    assert store.data("leader")["episode"].tolist() == [100, 100, 100, 200, 200]
    assert store.data("leader")["step"].tolist() == [0, 1, 2, 0, 1]
    assert store.data("leader")["observation"][:3].eq(100.0).all()
    assert pool.fill("leader") == 2
    events = pool.add("leader", piece("leader", 300, 3), 40.0, episode=3)
    # the carried steps 2, 3 of id 200 (20) plus id 300 (40): mean 30
    assert events == [SwapEvent("leader", 3, 5, 15.0, 30.0)]
    assert store.data("leader")["episode"].tolist() == [200, 200, 300, 300, 300]
    assert store.data("leader")["step"].tolist() == [2, 3, 0, 1, 2]
    assert pool.fill("leader") == 0


def test_one_long_trajectory_can_swap_twice():
    store = make_store()
    pool = SelfImitationPool(store, capacity=5)
    events = pool.add("leader", piece("leader", 400, 12), 7.0, episode=9)
    assert events == [SwapEvent("leader", 9, 5, 2.0, 7.0), SwapEvent("leader", 9, 5, 7.0, 7.0)]
    assert pool.fill("leader") == 2
    assert store.data("leader")["step"].tolist() == [5, 6, 7, 8, 9]


def test_groups_are_independent():
    store = make_store()
    pool = SelfImitationPool(store, capacity=4)
    pool.add("follower", piece("follower", 101, 3), 8.0, episode=1)
    events = pool.add("leader", piece("leader", 100, 4), 5.0, episode=1)
    assert [e.group for e in events] == ["leader"]
    assert pool.fill("follower") == 3
    assert store.mean_episode_return("follower") == 3.0 and store.size("follower") == 4
    assert pool.add("follower", piece("follower", 201, 1), 4.0, episode=2) == [
        SwapEvent("follower", 2, 4, 3.0, 6.0)
    ]


def test_disabled_pool_never_swaps():
    store = make_store()
    pool = SelfImitationPool(store, capacity=2, enabled=False)
    for i in range(5):
        assert pool.add("leader", piece("leader", 100 + i, 3), 50.0, episode=i) == []
    assert pool.fill("leader") == 0 and pool.swaps == []
    assert store.mean_episode_return("leader") == 2.0 and store.size("leader") == 4


def test_state_round_trip():
    store = make_store()
    pool = SelfImitationPool(store, capacity=5)
    pool.add("leader", piece("leader", 100, 4), 10.0, episode=1)
    pool.add("leader", piece("leader", 200, 3), 20.0, episode=2)  # swap, then 2 pairs of id 200 wait
    pool.add("follower", piece("follower", 201, 2), 6.0, episode=2)
    state, store_state = pool.state_dict(), store.state_dict()

    store2 = make_store()
    store2.load_state_dict(store_state)
    pool2 = SelfImitationPool(store2, capacity=5)
    pool2.load_state_dict(state)
    assert pool2.fill("leader") == 2 and pool2.fill("follower") == 2 and pool2.swaps == pool.swaps
    assert pool.add("leader", piece("leader", 300, 3), 50.0, episode=3) == pool2.add(
        "leader", piece("leader", 300, 3), 50.0, episode=3
    )
    assert pool2.swaps[-1] == SwapEvent("leader", 3, 5, 15.0, 35.0)
    assert torch.equal(store.data("leader")["step"], store2.data("leader")["step"])
    with pytest.raises(ValueError, match="capacity is 5, but this pool has 6"):
        SelfImitationPool(make_store(), capacity=6).load_state_dict(state)


def test_invalid_use_fails_fast():
    pool = SelfImitationPool(make_store(), capacity=5)
    with pytest.raises(KeyError, match="unknown group 'wingman'"):
        pool.add("wingman", piece("leader", 1, 2), 1.0, episode=0)
    two_ids = torch.cat([piece("leader", 1, 2), piece("leader", 2, 2)])
    with pytest.raises(ValueError, match=r"one trajectory id expected, got \[1, 2\]"):
        pool.add("leader", two_ids, 1.0, episode=0)
    with pytest.raises(ValueError, match=r"observation must be \(N, 2\)"):
        pool.add("leader", piece("follower", 3, 2), 1.0, episode=0)
    with pytest.raises(ValueError, match="capacity must be a positive int"):
        SelfImitationPool(make_store(), capacity=0)
