"""One seed's part of an algorithm (magaisil.algorithms.seed.SeedSlot): its streams and pool, built
complete per seed and checkpointed by themselves, so that a fresh slot loaded from a state continues as
the original does."""

from __future__ import annotations

import copy

import pytest
import torch
from test_algorithms import AcceptAll, episode, make_algo

from magaisil.algorithms.pool import JudgedPool, NoPool
from magaisil.algorithms.seed import SeedSlot
from magaisil.algorithms.topk import TopKPool
from magaisil.judges.desk import OfferDesk
from magaisil.seeding import derived_seed

# The keys a seed's ``algorithm`` checkpoint entry held before the slot existed (its layout is unchanged).
STREAM_KEYS = {"sample_generator", "action_generator"}
JUDGED_KEYS = {"pool", "swaps", "demo_reference", "pool_best"}


def judged(slot: SeedSlot, numbers: list[int]) -> OfferDesk:
    """Accept every trajectory of these episodes into the slot's pool, as the training loop's desk does."""
    desk = OfferDesk(AcceptAll(), slot.store)
    episodes = [episode(n, 100.0 + n, 50.0 + n) for n in numbers]
    desk.exchange(episodes, slot.pool.accept)
    desk.exchange([], slot.pool.accept)  # the next batch's poll delivers the decisions
    return desk


def draws(slot: SeedSlot) -> tuple[torch.Tensor, torch.Tensor]:
    return torch.randperm(50, generator=slot.sample_generator), torch.rand(
        7, generator=slot.action_generator, device=slot.action_generator.device
    )


def test_a_slots_streams_are_its_seeds() -> None:
    algo, _ = make_algo("magail", 1, "seed=7")
    (slot,) = algo.slots
    assert (slot.seed, slot.index) == (7, 0) and isinstance(slot.pool, NoPool)
    expected = torch.Generator().manual_seed(7)
    assert torch.equal(
        torch.randperm(50, generator=slot.sample_generator), torch.randperm(50, generator=expected)
    )
    actions = torch.Generator().manual_seed(derived_seed(7, "actions"))
    assert torch.equal(torch.rand(7, generator=slot.action_generator), torch.rand(7, generator=actions))
    assert set(slot.state_dict()) == STREAM_KEYS  # no pool: nothing else


def test_a_judged_slot_round_trips_its_streams_pool_swaps_and_references() -> None:
    """Capacity 8 and 4-step trajectories: episodes 0 and 1 swap each group once, episode 2 half fills the
    next pool. A fresh slot loaded from the state then draws, fills and swaps exactly as the original."""
    overrides = ("algo.pool_capacity=8", "algo.bc_on_swap_steps=0")
    algo, _ = make_algo("magaisil", 1, *overrides)
    (slot,) = algo.slots
    assert isinstance(slot.pool, JudgedPool)
    draws(slot)  # the streams moved from their seeding
    judged(slot, [0, 1, 2])
    assert slot.pool.swap_episodes("leader") == [1] and slot.pool.fill("leader") == 4
    state = copy.deepcopy(slot.state_dict())
    store_state = copy.deepcopy(slot.store.state_dict())  # the store is checkpointed beside the slot
    assert set(state) == STREAM_KEYS | JUDGED_KEYS

    fresh, _ = make_algo("magaisil", 1, *overrides)
    (other,) = fresh.slots
    assert other.pool.fill("leader") == 0 and not other.pool.swaps
    other.store.load_state_dict(store_state)
    other.load_state_dict(state)
    for a, b in zip(draws(slot), draws(other)):  # the random streams continue where they were
        assert torch.equal(a, b)
    assert other.pool.swaps == slot.pool.swaps and other.pool.fill("leader") == 4
    shipped = episode(99, 10.0, 10.0)
    ours, theirs = slot.pool.reference_episode(shipped), other.pool.reference_episode(shipped)
    assert {a: t.eval_return for a, t in theirs.agents.items()} == {
        a: t.eval_return for a, t in ours.agents.items()
    }
    assert theirs.agents["leader_0"].eval_return == pytest.approx(101.0)  # the best of the swapped pool
    judged(slot, [3])  # completes the next pool: a second swap, from the loaded pool's half too
    judged(other, [3])
    assert other.pool.swaps == slot.pool.swaps and len(slot.pool.swaps) == 4
    for g in algo.groups:
        assert other.store.episode_returns(g) == slot.store.episode_returns(g)
        assert torch.equal(other.store.data(g).get("observation"), slot.store.data(g).get("observation"))


def test_a_top_k_slot_round_trips_its_lists_and_refreshes() -> None:
    overrides = ("algo.top_k=2", "algo.bc_on_swap_steps=0")
    algo, _ = make_algo("gasil", 1, *overrides)
    (slot,) = algo.slots
    assert isinstance(slot.pool, TopKPool)
    assert slot.pool.on_episodes([episode(0, 1e4, 1e4)]) is True
    state = copy.deepcopy(slot.state_dict())
    store_state = copy.deepcopy(slot.store.state_dict())
    assert set(state) == STREAM_KEYS | {"top", "refreshes"} and state["refreshes"] == 2

    fresh, _ = make_algo("gasil", 1, *overrides)
    (other,) = fresh.slots
    other.store.load_state_dict(store_state)
    other.load_state_dict(state)
    assert other.pool.refreshes == 2
    later = [episode(1, 2e4, -1e5), episode(2, 5e3, 3e4)]
    assert slot.pool.on_episodes(later) is other.pool.on_episodes(later) is True
    for g in algo.groups:
        assert [(r, i) for r, i, _ in other.pool.top[g]] == [(r, i) for r, i, _ in slot.pool.top[g]]
        assert other.store.episode_returns(g) == slot.store.episode_returns(g)
    assert other.pool.metrics() == slot.pool.metrics()


def test_freezing_a_seed_is_its_slots_state_and_the_update_mask() -> None:
    """A seed at its budget is marked in its own slot; the algorithm's step mask is read from the slots, and
    a frozen seed takes no PPO minibatch and draws nothing from its stream."""
    algo, _ = make_algo("magail", 1, seeds=(0, 1))
    assert [slot.training for slot in algo.slots] == [True, True]
    algo.freeze(1)
    assert [slot.training for slot in algo.slots] == [True, False]
    assert algo.active.tolist() == [True, False]
    frozen = algo.slots[1].sample_generator.get_state()
    plan = algo._minibatch_plan(40, [2.0, 2.0])
    assert len(plan[0]) == 2 * algo.algo.ppo.updates_per_episode and plan[1] == []
    assert torch.equal(algo.slots[1].sample_generator.get_state(), frozen)
