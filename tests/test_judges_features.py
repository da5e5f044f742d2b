"""What the learned judge reads of a trajectory (magaisil/judges/features.py): summaries of the
plotted series and the actions, with hand-computed values, and nothing of the evaluation reward."""

import numpy as np
import pytest

from magaisil.data.episode import AgentTrajectory
from magaisil.judges.features import FEATURES, summarize


def follower() -> AgentTrajectory:
    return AgentTrajectory(
        agent="follower_0",
        group="follower",
        observations=np.zeros((4, 8), np.float32),
        actions=np.array([0, 0, 2, 1]),
        eval_rewards=np.array([1.0, -5.0, 2.0, 0.5], np.float32),
        positions=np.zeros((5, 2), np.float32),
        headings=np.array([0.0, 0.1, 0.1, -0.1, 3.1], np.float32),
        wall_distance=np.array([10.0, 12.0, 8.0, 14.0], np.float32),
        leader_distance=np.array([5.0, 7.0, 9.0, 11.0], np.float32),
        heading_deviation=np.array([0.2, -0.4, 0.0, 0.1], np.float32),
    )


def test_the_summaries_are_those_of_the_plotted_series():
    x = dict(zip(FEATURES, summarize(follower())))
    turns = [0.1, 0.0, 0.2, 3.2 - 2 * np.pi]  # wrapped to (-pi, pi]
    expected = {
        "steps_per_100": 0.04,
        "wall_mean": 11.0,
        "wall_std": np.sqrt(5.0),
        "wall_min": 8.0,
        "wall_p10": 8.6,  # numpy's linear percentile of 8, 10, 12, 14
        "turn_rate": np.mean(np.abs(turns)),
        "action_switches": 2 / 3,
        "gap_mean": 8.0,
        "gap_std": np.sqrt(5.0),
        "gap_min": 5.0,
        "gap_max": 11.0,
        "heading_abs_mean": 0.175,
        "heading_abs_max": 0.4,
    }
    assert set(x) == set(expected)
    for name, value in expected.items():
        assert x[name] == pytest.approx(value, rel=1e-5, abs=1e-6), name


def test_a_leader_has_no_gap_nor_heading_features():
    traj = follower()
    traj.leader_distance = traj.heading_deviation = None
    x = dict(zip(FEATURES, summarize(traj)))
    assert all(x[f] == 0.0 for f in FEATURES if f.startswith(("gap", "heading"))) and x["wall_min"] == 8.0


def test_it_never_touches_the_evaluation_reward():
    traj = follower()
    before = summarize(traj)
    del traj.eval_rewards  # any read of it would now raise AttributeError
    assert np.array_equal(summarize(traj), before)
