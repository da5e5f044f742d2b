"""magaisil.plotting.trajectories: the pipe's walls, paths, start and end markers, goal, obstacles, the
demonstration in red, highlighting, and the heading ticks where the vehicle skids."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from plotting_episodes import SPEED, STEPS, is_red, lines_by_gid, straight_episode

from magaisil.envs.geometry import Task, load_task
from magaisil.plotting import plot_trajectories


@pytest.fixture(scope="module")
def task1() -> Task:
    return load_task("task1")


@pytest.fixture(scope="module")
def task2() -> Task:
    return load_task("task2")


def test_trajectories_draw_walls_paths_markers_and_goal(task1: Task) -> None:
    ep = straight_episode()
    fig = plot_trajectories(task1, [ep])
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    walls = lines_by_gid(ax, "wall:")
    assert sorted(w.get_gid() for w in walls) == ["wall:cap", "wall:left", "wall:right"]
    assert all(to_rgb(w.get_color()) == (0.0, 0.0, 0.0) for w in walls)
    np.testing.assert_allclose(lines_by_gid(ax, "wall:cap")[0].get_xydata(), [[-60, 15], [-60, -15]])
    assert len(ax.patches) == 0  # task1 has no obstacles
    paths = {line.get_gid(): line for line in lines_by_gid(ax, "path:")}
    assert set(paths) == {"path:episode 0:leader_0", "path:episode 0:follower_0"}
    assert paths["path:episode 0:leader_0"].get_linestyle() == "-"
    assert paths["path:episode 0:follower_0"].get_linestyle() == "--"
    np.testing.assert_allclose(paths["path:episode 0:leader_0"].get_xydata()[-1], [18 + SPEED * STEPS, 0])
    assert len(lines_by_gid(ax, "start:")) == 2 and len(lines_by_gid(ax, "end:")) == 2
    assert lines_by_gid(ax, "end:")[0].get_marker() == "s"
    np.testing.assert_allclose(lines_by_gid(ax, "goal")[0].get_xydata(), [[240, 0]])
    assert ax.get_aspect() == 1.0
    assert lines_by_gid(ax, "reference:") == []


def test_trajectories_task2_obstacles_reference_and_labels(task2: Task) -> None:
    episodes = {
        "MAGAISIL": straight_episode(y=1.0),
        "MAGAIL optimal": straight_episode(y=-1.0, success=False),
    }
    fig = plot_trajectories(task2, episodes, reference=straight_episode(episode=3, y=4.0), title="Task II")
    (ax,) = fig.axes
    assert len(ax.patches) == 6
    for patch, obstacle in zip(ax.patches, task2.obstacles):
        assert patch.get_fill() and patch.get_facecolor()[:3] == pytest.approx(to_rgb("0.6"))
        np.testing.assert_allclose(patch.get_xy()[:4], obstacle.corners())
    refs = lines_by_gid(ax, "reference:")
    assert len(refs) == 2 and all(is_red(r) for r in refs)
    assert all(r.get_linewidth() < 1.2 for r in refs)
    colors = {to_rgb(line.get_color()) for line in lines_by_gid(ax, "path:")}
    assert len(colors) == 2 and (1.0, 0.0, 0.0) not in colors
    assert lines_by_gid(ax, "end:MAGAIL optimal")[0].get_marker() == "X"  # terminated episode
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert {"MAGAISIL", "MAGAIL optimal", "demonstration", "end (terminated)"} <= set(legend)
    assert ax.get_title() == "Task II"


def test_trajectories_highlight_and_unknown_agent(task1: Task) -> None:
    fig = plot_trajectories(task1, straight_episode(), highlight="follower_0")
    paths = {line.get_gid(): line for line in lines_by_gid(fig.axes[0], "path:")}
    assert (
        paths["path:episode 0:follower_0"].get_linewidth() > paths["path:episode 0:leader_0"].get_linewidth()
    )
    with pytest.raises(ValueError, match="follower_7.*leader_0"):
        plot_trajectories(task1, straight_episode(), highlight="follower_7")
    with pytest.raises(ValueError, match="no episodes"):
        plot_trajectories(task1, [])


def test_trajectories_into_given_axes(task1: Task) -> None:
    fig = Figure()
    left, right = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    assert plot_trajectories(task1, [straight_episode()], ax=right) is fig
    assert len(lines_by_gid(right, "path:")) == 2 and len(left.lines) == 0


def test_trajectories_show_the_heading_where_the_vehicle_skids() -> None:
    from magaisil.data.demos import demo_paths
    from magaisil.data.episode import load_episodes
    from magaisil.plotting.trajectories import sideslip_deg

    task = load_task("task1")
    nomoto = load_episodes(demo_paths("task1", "optimal")[1])[0]
    skidding = load_episodes(demo_paths("task1", "optimal", dynamics="manoeuvring")[1])[0]
    leader = nomoto.agents["leader_0"]
    assert np.abs(sideslip_deg(leader.positions, leader.headings)).max() < 0.5  # the path is the heading
    leader = skidding.agents["leader_0"]
    assert 3.0 < np.abs(sideslip_deg(leader.positions, leader.headings)).max() < 6.0  # REMUS in its turns
    gids = lambda fig: {line.get_gid().split(":")[0] for line in fig.axes[0].lines if line.get_gid()}  # noqa: E731
    assert "heading" not in gids(plot_trajectories(task, [nomoto]))
    assert "heading" in gids(plot_trajectories(task, [skidding]))
    assert "heading" in gids(plot_trajectories(task, [nomoto], headings=True))
