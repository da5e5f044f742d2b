"""magaisil.plotting.pipe: one drawing of the task for figures and env frames, guides from the env config."""

from __future__ import annotations

import numpy as np
import pytest
from plotting_episodes import lines_by_gid, straight_episode

from magaisil.envs import render
from magaisil.envs.config import env_config
from magaisil.envs.geometry import Task, load_task
from magaisil.plotting import pipe, plot_time_series, plot_trajectories


@pytest.fixture(scope="module")
def task2() -> Task:
    return load_task("task2")


def test_guides_are_read_from_the_env_config(monkeypatch: pytest.MonkeyPatch) -> None:
    """The time series' dotted guides are the reward section's numbers, not constants of the plotting code."""
    base = env_config()
    assert pipe.guides()["wall_distance"][0] == base.reward.safe_distance == 17.3
    assert pipe.guides()["leader_distance"][0] == base.reward.follow_distance == 18.0
    changed = env_config({"reward.safe_distance": 12.5, "reward.follow_distance": 21.0})
    monkeypatch.setattr("magaisil.envs.config.env_config", lambda: changed)
    pipe.guides.cache_clear()
    try:
        fig = plot_time_series(straight_episode(), quantity="wall_distance")
        (guide,) = lines_by_gid(fig.axes[0], "guide")
        assert guide.get_ydata()[0] == 12.5 and "12.5 m" in guide.get_label()
        fig = plot_time_series(straight_episode(), quantity="leader_distance")
        assert lines_by_gid(fig.axes[0], "guide")[0].get_ydata()[0] == 21.0
    finally:
        pipe.guides.cache_clear()


def test_one_pipe_drawing_for_figures_and_frames(task2: Task) -> None:
    """Trajectory figures and env frames draw the same walls, cap, obstacles and goal; frames fill water."""
    fig = plot_trajectories(task2, [straight_episode()])
    canvas = render._FrameCanvas(task2, 200, 150)
    for ax in (fig.axes[0], canvas.ax):
        assert sorted(line.get_gid() for line in lines_by_gid(ax, "wall:")) == [
            "wall:cap",
            "wall:left",
            "wall:right",
        ]
        np.testing.assert_array_equal(lines_by_gid(ax, "wall:left")[0].get_xydata(), task2.left_wall)
        obstacles = [p for p in ax.patches if (p.get_gid() or "").startswith("obstacle:")]
        assert len(obstacles) == len(task2.obstacles) > 0
        assert len(lines_by_gid(ax, "goal")) == 1
    assert [p.get_gid() for p in canvas.ax.patches].count("water") == 1
    assert "water" not in [p.get_gid() for p in fig.axes[0].patches]
