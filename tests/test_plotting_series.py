"""magaisil.plotting.series: the paper's time series (units, guides, the red reference) and the trainer's
episode panel."""

from __future__ import annotations

import numpy as np
import pytest
from plotting_episodes import STEPS, is_red, lines_by_gid, straight_episode

from magaisil.envs.geometry import Task, load_task
from magaisil.plotting import plot_episode_panel, plot_time_series


@pytest.fixture(scope="module")
def task2() -> Task:
    return load_task("task2")


def test_time_series_heading_in_degrees_with_guide_and_red_reference() -> None:
    ref = straight_episode(steps=60)
    ref.agents["follower_0"].heading_deviation = np.radians(np.linspace(-30, 30, 60))
    fig = plot_time_series([straight_episode()], quantity="heading_deviation", reference=ref)
    (ax,) = fig.axes
    (series,) = lines_by_gid(ax, "series:")  # the leader records no heading deviation
    assert series.get_gid() == "series:episode 0:follower_0"
    np.testing.assert_allclose(series.get_xdata(), np.arange(STEPS))
    np.testing.assert_allclose(series.get_ydata(), 5.0, rtol=1e-5)
    (reference,) = lines_by_gid(ax, "reference:")
    assert is_red(reference)
    np.testing.assert_allclose(reference.get_ydata()[[0, -1]], [-30.0, 30.0], rtol=1e-5)
    (guide,) = lines_by_gid(ax, "guide")
    assert guide.get_ydata()[0] == 0.0 and not is_red(guide)
    assert ax.get_xlabel() == "env step" and "deg" in ax.get_ylabel()


@pytest.mark.parametrize(
    ("quantity", "guide", "n_series"),
    [("wall_distance", 17.3, 2), ("leader_distance", 18.0, 1), ("eval_reward", 1.0, 2)],
)
def test_time_series_guides_and_agents(quantity: str, guide: float, n_series: int) -> None:
    fig = plot_time_series({"a": straight_episode(), "b": straight_episode(y=2.0)}, quantity=quantity)
    ax = fig.axes[0]
    assert len(lines_by_gid(ax, "series:")) == 2 * n_series
    assert lines_by_gid(ax, "guide")[0].get_ydata()[0] == pytest.approx(guide)
    one = plot_time_series({"a": straight_episode()}, quantity=quantity, agent="follower_0").axes[0]
    (line,) = lines_by_gid(one, "series:")
    expected = {"wall_distance": 17.3, "leader_distance": 18.0, "eval_reward": 0.9}[quantity]
    np.testing.assert_allclose(line.get_ydata(), expected, rtol=1e-6)


def test_time_series_rejects_bad_quantity_and_agent() -> None:
    with pytest.raises(ValueError) as err:
        plot_time_series([straight_episode()], quantity="speed")
    for name in ("wall_distance", "leader_distance", "heading_deviation", "eval_reward"):
        assert name in str(err.value)
    with pytest.raises(ValueError, match="followers only.*leader_0"):
        plot_time_series([straight_episode()], quantity="leader_distance", agent="leader_0")
    with pytest.raises(ValueError, match="follower_3"):
        plot_time_series([straight_episode()], quantity="wall_distance", agent="follower_3")


def test_the_trainers_panel_leaves_the_returns_out_unless_asked(task2: Task) -> None:
    ep = straight_episode(episode=12)
    returns = ", ".join(f"{n} {r:.1f}" for n, r in ep.eval_returns().items())
    hidden = plot_episode_panel(task2, ep, show_returns=False).get_suptitle()
    shown = plot_episode_panel(task2, ep).get_suptitle()
    assert "evaluation" not in hidden and "50.0" not in hidden and "after 50 steps" in hidden
    assert shown == f"{hidden}\nevaluation return: {returns}"


def test_episode_panel_has_trajectory_and_four_series(task2: Task) -> None:
    ep = straight_episode(episode=12, success=False)
    fig = plot_episode_panel(task2, ep, reference=straight_episode(y=3.0), agent="follower_0")
    traj, leader_wall, follower_wall, gap, heading = fig.axes
    assert len(traj.patches) == 6 and len(lines_by_gid(traj, "path:")) == 2
    for ax, agent in (
        (leader_wall, "leader_0"),
        (follower_wall, "follower_0"),
        (gap, "follower_0"),
        (heading, "follower_0"),
    ):
        (series,) = lines_by_gid(ax, "series:")
        assert series.get_gid().endswith(agent)
        (reference,) = lines_by_gid(ax, "reference:")
        assert is_red(reference)
    assert [ax.get_ylabel()[:8] for ax in (leader_wall, gap, heading)] == ["distance", "leader-f", "heading "]
    highlighted = lines_by_gid(follower_wall, "series:")[0].get_linewidth()
    assert highlighted > lines_by_gid(leader_wall, "series:")[0].get_linewidth()
    title = fig.get_suptitle()
    assert "wall_collision" in title and "episode 12" in title and "follower_0" in title
    assert "45.0" in title  # follower evaluation return 0.9 * 50
