"""magaisil.plotting.common: a saved figure is a PNG written atomically, readable, and closed."""

from __future__ import annotations

from pathlib import Path

import pytest
from plotting_episodes import PNG_SIGNATURE, straight_episode

from magaisil.envs.geometry import Task, load_task
from magaisil.plotting import plot_trajectories, save_figure


@pytest.fixture(scope="module")
def task1() -> Task:
    return load_task("task1")


def test_save_figure_writes_png_and_closes(tmp_path: Path, task1: Task) -> None:
    fig = plot_trajectories(task1, [straight_episode()])
    out = save_figure(fig, tmp_path / "nested" / "dir" / "traj.png")
    assert out == tmp_path / "nested" / "dir" / "traj.png"
    data = out.read_bytes()
    assert data[:8] == PNG_SIGNATURE and len(data) > 10_000
    assert fig.axes == []  # closed
    assert [p.name for p in out.parent.iterdir()] == ["traj.png"]  # no temporary file left behind
    assert out.stat().st_mode & 0o044  # readable by a web server running as another user (umask allowing)
