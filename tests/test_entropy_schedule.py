"""The entropy schedule of variant ``sharpen`` (a final low-temperature phase): the coefficient each seed's
PPO step uses, by the fraction of its budget it has finished, and what it does to the policy."""

from __future__ import annotations

import pytest
import torch
from omegaconf import OmegaConf
from test_algorithms import make_algo, make_cfg, rollout

from magaisil.algorithms.schedule import entropy_coeffs
from magaisil.config import validate_train

SHARPEN = ("+variant=sharpen", "episodes=100")


def test_default_has_no_schedule() -> None:
    algo, _ = make_algo("magaisil")
    assert not algo._scheduled
    assert "schedule_episodes" not in algo.seed_state_dict(0)  # the paper's checkpoints are as they were


def test_coefficient_per_seed_follows_its_own_budget() -> None:
    algo, _ = make_algo("magaisil", 1, *SHARPEN, seeds=(0, 1, 2))
    for slot, seen in zip(algo.slots, (40, 75, 100)):
        slot.episodes = seen
    # 0.01 until half the budget, then linear to -0.02 at its end: 0.01 - 0.03 * (0.75 - 0.5) / 0.5
    assert entropy_coeffs(algo.algo.ppo, algo.slots).tolist() == pytest.approx(
        [0.01, -0.005, -0.02], abs=1e-7
    )


def test_on_episodes_advances_the_clock_and_a_checkpoint_keeps_it() -> None:
    algo, env = make_algo("magaisil", 1, *SHARPEN)
    slot = algo.slots[0]
    episodes = algo_episodes(algo, env)
    algo.on_episodes(episodes, slot)
    assert slot.episodes == len(episodes) > 0
    fresh, _ = make_algo("magaisil", 1, *SHARPEN)
    fresh.load_seed_state_dict(0, algo.seed_state_dict(0))
    assert fresh.slots[0].episodes == len(episodes)


def algo_episodes(algo, env):
    from magaisil.data.rollout import EpisodeTracker

    tracker = EpisodeTracker("task1", env.group_map, env.batch_size[0])
    return tracker.process(rollout(algo, env, 80))


def _actor_entropy_after_update(seen: int, *overrides: str) -> tuple[float, dict]:
    torch.manual_seed(0)
    algo, env = make_algo("magaisil", 1, *overrides)
    algo.slots[0].episodes = seen
    batch = rollout(algo, env, 40)
    algo.relabel(batch)
    algo.update_policy(batch, 2.0)
    with torch.no_grad():
        logits = algo.actors["follower"][0](batch.select(("follower", "observation")).clone())
        p = torch.softmax(logits.get(("follower", "logits")), -1)
    return float(-(p * p.log()).sum(-1).mean()), algo.actors.state_dict()


def test_schedule_at_its_start_is_the_paper_update_and_at_its_end_sharpens() -> None:
    paper_h, paper_w = _actor_entropy_after_update(0)
    start_h, start_w = _actor_entropy_after_update(0, *SHARPEN)
    assert all(torch.equal(paper_w[k], start_w[k]) for k in paper_w)  # 0.01 as a tensor: the same update
    end_h, _ = _actor_entropy_after_update(100, *SHARPEN)
    assert end_h < paper_h - 1e-3  # the entropy penalty lowers the policy's entropy in the same step


def test_anneal_fraction_outside_the_budget_fails_naming_it() -> None:
    cfg = make_cfg("algo=magaisil", "algo.ppo.entropy_coeff_final=0.0", "algo.ppo.entropy_anneal_from=1.0")
    with pytest.raises(ValueError, match="entropy_anneal_from"):
        validate_train(OmegaConf.to_object(cfg))
