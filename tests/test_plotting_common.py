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


DRAW_LOG_AXIS = """
import logging, sys
logging.basicConfig(stream=sys.stdout, level=logging.INFO)  # as Hydra's console handler does
if sys.argv[1] == "magaisil":
    import magaisil.plotting.common as common
    fig = common.new_figure((2, 2))
else:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure((2, 2))
    FigureCanvasAgg(fig)
ax = fig.add_subplot()
ax.semilogy([1, 2, 3], [1, 100, 10000])  # log ticks are mathtext, which loads the STIX fonts' fallbacks
fig.canvas.draw()
print("drawn")
"""


def test_a_font_cache_without_the_mathtext_fonts_does_not_chatter(tmp_path: Path) -> None:
    """CI's failure: another matplotlib's font cache lacked STIX and Computer Modern, and each app printed
    ~20 ``findfont`` warnings onto its stdout. The same cache here: plain matplotlib warns, magaisil's
    figures do not."""
    import copy
    import os
    import subprocess
    import sys

    from matplotlib import font_manager as fm

    cache = copy.copy(fm.fontManager)
    cache.ttflist = [f for f in cache.ttflist if not f.name.startswith(("STIX", "cm"))]
    fm.json_dump(cache, tmp_path / f"fontlist-v{fm.FontManager.__version__}.json")
    env = {**os.environ, "MPLCONFIGDIR": str(tmp_path)}

    def draw(who: str) -> subprocess.CompletedProcess[str]:
        cmd = [sys.executable, "-c", DRAW_LOG_AXIS, who]
        return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120, check=True)

    plain = draw("matplotlib")
    assert "findfont: Font family ['STIXGeneral'] not found" in plain.stdout  # the cache reproduces CI's
    ours = draw("magaisil")
    assert ours.stdout == "drawn\n" and "findfont" not in ours.stderr
