"""EpisodeTracker cuts [B, T] rollout batches into episodes: an episode that spans batches is joined, the
episodes of one batch come out in order of ending, and each agent's arrays hold what the batch said.

The batch is made by hand: two environments, two batches of four steps, one leader and one follower. Every
value is a function of the environment ``b`` and its global step ``g`` (batch * 4 + t), so each expected
number below can be read off the layout:

    env 0: ends at g=1 (success), then at g=7 (truncated)   -> episodes 0 (g 0..1) and 2 (g 2..7)
    env 1: ends at g=4 (collision)                          -> episode 1 (g 0..4)
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from magaisil.data.rollout import EpisodeTracker
from magaisil.envs.core import REASON

B, T, SECTORS = 2, 4, 2
GROUPS = {"leader": ["leader_0"], "follower": ["follower_0"]}
ENDS = {(0, 1): "success", (0, 7): "truncated", (1, 4): "collision"}  # (env, global step) -> end reason


def batch(j: int) -> TensorDict:
    """Batch ``j`` of the layout in the module docstring."""
    g = torch.arange(j * T, (j + 1) * T, dtype=torch.float32).expand(B, T)  # [B, T] global step
    env = torch.arange(B, dtype=torch.float32)[:, None].expand(B, T)
    done = torch.zeros(B, T, 1, dtype=torch.bool)
    reason = torch.zeros(B, T, 1, dtype=torch.int64)
    for (b, step), name in ENDS.items():
        if j * T <= step < (j + 1) * T:
            done[b, step - j * T], reason[b, step - j * T] = True, REASON[name]
    # observation: [g, g / 100, sonar 5 - g / 2, sonar 3]: the wall distance is min(5 - g / 2, 3)
    obs = torch.stack([g, g / 100, 5 - g / 2, torch.full_like(g, 3.0)], -1)[:, :, None]  # [B, T, 1, 4]
    group = {
        "observation": obs,
        "action": (g.long() % 5)[:, :, None],
        "position": torch.stack([g, env], -1)[:, :, None],
        "heading": (g / 10)[:, :, None],
    }
    next_group = {
        "position": torch.stack([g + 1, env], -1)[:, :, None],
        "heading": ((g + 1) / 10)[:, :, None],
    }
    sign = {"leader": 1.0, "follower": -1.0}
    return TensorDict(
        {
            **{name: dict(group) for name in GROUPS},
            "next": {
                **{
                    name: {**next_group, "eval_reward": (sign[name] * (g + 100 * env))[:, :, None, None]}
                    for name in GROUPS
                },
                "done": done,
                "end_reason": reason,
                "success": reason == REASON["success"],
            },
        },
        batch_size=[B, T],
    )


def tracker() -> EpisodeTracker:
    return EpisodeTracker("task1", GROUPS, num_envs=B, sectors=SECTORS)


def test_episodes_span_batches_and_come_out_in_order_of_ending() -> None:
    track = tracker()
    first = track.process(batch(0))
    assert [(e.episode, e.length, e.end_reason, e.success) for e in first] == [(0, 2, "success", True)]
    assert first[0].eval_returns() == {"leader_0": 1.0, "follower_0": -1.0}  # g 0 + 1
    second = track.process(batch(1))
    # env 1 ends at t=0 of this batch, env 0 at t=3: ordered by the step they ended at, then by env
    assert [(e.episode, e.length, e.end_reason, e.success) for e in second] == [
        (1, 5, "collision", False),
        (2, 6, "truncated", False),
    ]
    assert second[0].eval_returns() == {"leader_0": 510.0, "follower_0": -510.0}  # 100 + ... + 104
    assert second[1].eval_returns() == {"leader_0": 27.0, "follower_0": -27.0}  # 2 + ... + 7
    assert track.finished == 3
    assert all(e.task == "task1" for e in first + second)


def test_each_agents_arrays_are_its_steps_with_the_final_pose_appended() -> None:
    track = tracker()
    track.process(batch(0))
    episode = track.process(batch(1))[1]  # env 0, global steps 2..7
    leader, follower = episode.agents["leader_0"], episode.agents["follower_0"]
    assert (leader.agent, leader.group, follower.group) == ("leader_0", "leader", "follower")
    np.testing.assert_array_equal(leader.actions, [2, 3, 4, 0, 1, 2])  # g % 5
    assert leader.actions.dtype == np.int64 and leader.observations.dtype == np.float32
    assert leader.observations.shape == (6, 4)
    np.testing.assert_array_equal(leader.eval_rewards, [2, 3, 4, 5, 6, 7])
    np.testing.assert_array_equal(follower.eval_rewards, [-2, -3, -4, -5, -6, -7])
    np.testing.assert_array_equal(leader.positions[:, 0], [2, 3, 4, 5, 6, 7, 8])  # T + 1 rows: the last
    np.testing.assert_array_equal(leader.positions[:, 1], np.zeros(7))  # is the final step's next pose
    np.testing.assert_allclose(leader.headings, np.arange(2, 9) / 10, rtol=1e-6)
    np.testing.assert_array_equal(leader.wall_distance, [3, 3, 3, 2.5, 2, 1.5])  # min of the sonar sectors
    assert leader.leader_distance is None and leader.heading_deviation is None  # followers' measures only
    np.testing.assert_array_equal(follower.leader_distance, [2, 3, 4, 5, 6, 7])  # observation column 0
    np.testing.assert_allclose(follower.heading_deviation, np.arange(2, 8) / 100, rtol=1e-6)  # column 1


def test_reset_forgets_unfinished_episodes_and_keeps_counting() -> None:
    track = tracker()
    track.process(batch(0))
    track.reset()  # env 0's steps 2..3 and env 1's 0..3 are dropped
    ended = track.process(batch(1))
    assert [(e.episode, e.length) for e in ended] == [(1, 1), (2, 4)]
    assert ended[0].eval_returns()["leader_0"] == 104.0  # only g 4 of env 1
    assert ended[1].eval_returns()["leader_0"] == pytest.approx(4 + 5 + 6 + 7)
