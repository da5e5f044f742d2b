"""magaisil.data.episode: an episode's totals, and the .npz file of episodes read back as written (a leader
without the followers' series, dtypes kept) or refused in one line naming the file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from magaisil.data.episode import AgentTrajectory, Episode, load_episodes, save_episodes


def trajectory(agent: str, steps: int, reward: float) -> AgentTrajectory:
    follower = agent.startswith("follower")
    return AgentTrajectory(
        agent=agent,
        group="follower" if follower else "leader",
        observations=np.arange(steps * 3, dtype=np.float32).reshape(steps, 3),
        actions=np.arange(steps, dtype=np.int64) % 5,
        eval_rewards=np.full(steps, reward, dtype=np.float32),
        positions=np.zeros((steps + 1, 2), dtype=np.float32),
        headings=np.linspace(0.0, 1.0, steps + 1, dtype=np.float32),
        wall_distance=np.full(steps, 12.5, dtype=np.float32),
        leader_distance=np.full(steps, 4.0, dtype=np.float32) if follower else None,
        heading_deviation=np.full(steps, 0.25, dtype=np.float32) if follower else None,
    )


def episodes() -> list[Episode]:
    first = Episode(0, "task1", "success", True, {"leader_0": trajectory("leader_0", 4, 1.5)})
    first.agents["follower_0"] = trajectory("follower_0", 4, -0.5)
    second = Episode(7, "task2", "collision", False, {"leader_0": trajectory("leader_0", 2, 3.0)})
    return [first, second]


def test_an_episode_totals_its_agents_rewards() -> None:
    first, second = episodes()
    assert first.length == 4 and second.length == 2
    assert first.eval_returns() == {"leader_0": 6.0, "follower_0": -2.0}
    assert second.agents["leader_0"].eval_return == 6.0


def test_episodes_read_back_as_written(tmp_path: Path) -> None:
    written = episodes()
    path = save_episodes(tmp_path / "sub" / "episodes.npz", written)
    assert sorted(p.name for p in path.parent.iterdir()) == ["episodes.npz"]  # no temporary file left
    read = load_episodes(path)
    assert [(e.episode, e.task, e.end_reason, e.success) for e in read] == [
        (0, "task1", "success", True),
        (7, "task2", "collision", False),
    ]
    for before, after in zip(written, read):
        assert list(after.agents) == list(before.agents)
        for name, traj in before.agents.items():
            back = after.agents[name]
            assert (back.agent, back.group) == (traj.agent, traj.group)
            for f in ("observations", "actions", "eval_rewards", "positions", "headings", "wall_distance"):
                got, want = getattr(back, f), getattr(traj, f)
                assert got.dtype == want.dtype and np.array_equal(got, want), (name, f)
    assert read[0].agents["follower_0"].leader_distance.tolist() == [4.0] * 4
    assert read[0].agents["leader_0"].leader_distance is None  # a leader has no follower series
    assert read[1].agents["leader_0"].heading_deviation is None


def test_an_unreadable_file_is_one_error_naming_it(tmp_path: Path) -> None:
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not an npz")
    with pytest.raises(ValueError, match=f"cannot read episodes from {garbage}"):
        load_episodes(garbage)
    no_index = tmp_path / "no_index.npz"
    np.savez(no_index, x=np.zeros(2))
    with pytest.raises(ValueError, match=f"cannot read episodes from {no_index}"):
        load_episodes(no_index)
    with pytest.raises(ValueError, match="cannot read episodes from .*missing.npz"):
        load_episodes(tmp_path / "missing.npz")
