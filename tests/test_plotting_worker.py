"""The plotting worker: figures drawn off the caller's thread, the same files as inline, failures raised."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest
from matplotlib.image import imread
from plotting_episodes import straight_episode

from magaisil.data.episode import Episode
from magaisil.envs.geometry import load_task
from magaisil.plotting.worker import PlotFailed, PlotWorker, draw_episode_panel


def _episode(number: int) -> Episode:
    """A distinct straight episode per number (its lateral offset), as the plotting tests draw them."""
    return straight_episode(40, episode=number, y=0.1 * (number % 10))


def _draw_all(kind: str, root: Path) -> dict[str, bytes]:
    task = load_task("task1")
    with PlotWorker(kind) as worker:
        for number in (99, 199, 299):
            path = root / kind / "plots" / f"episode_{number:06d}.png"
            worker.submit(draw_episode_panel, path, task, _episode(number), reference=_episode(0), dpi=40)
    return {p.name: p.read_bytes() for p in sorted((root / kind).rglob("*")) if p.is_file()}


def test_every_kind_writes_the_inline_files_and_only_them(tmp_path: Path) -> None:
    inline = _draw_all("inline", tmp_path)
    assert list(inline) == ["episode_000099.png", "episode_000199.png", "episode_000299.png"]
    threaded, child = _draw_all("thread", tmp_path), _draw_all("process", tmp_path)
    assert list(threaded) == list(child) == list(inline)  # the same names, no temporary file left behind
    assert threaded == child == inline  # the same bytes, drawn in this process or in the child
    assert all(imread(tmp_path / "process" / "plots" / n).shape[0] > 100 for n in child)  # valid PNGs


def _blocked(path: Path, gate: threading.Event) -> Path:
    assert gate.wait(30)
    path.write_text("drawn")
    return path


def test_submit_returns_before_the_figure_is_drawn_and_wait_waits_for_it(tmp_path: Path) -> None:
    gate = threading.Event()
    worker = PlotWorker("thread")
    worker.submit(_blocked, tmp_path / "a.png", gate)
    worker.submit(_blocked, tmp_path / "b.png", gate)
    assert not (tmp_path / "a.png").exists()  # the caller goes on while the worker draws
    gate.set()
    worker.wait()
    assert (tmp_path / "a.png").read_text() == (tmp_path / "b.png").read_text() == "drawn"
    worker.close()


@pytest.mark.parametrize("kind", ["thread", "process"])
def test_a_failed_drawing_is_raised_in_one_line_naming_its_file(tmp_path: Path, kind: str) -> None:
    worker = PlotWorker(kind)
    bad = tmp_path / "plots" / "episode_000099.png"
    worker.submit(draw_episode_panel, bad, load_task("task1"), None)  # no episode: the drawing fails
    with pytest.raises(PlotFailed) as caught:
        worker.wait()
    message = str(caught.value)
    assert "\n" not in message and str(bad) in message and "not drawn" in message
    assert not bad.exists()
    good = tmp_path / "plots" / "episode_000199.png"
    worker.submit(draw_episode_panel, good, load_task("task1"), _episode(199), dpi=30)  # the worker goes on
    worker.close()
    assert good.is_file()


def test_an_unknown_kind_fails_fast_naming_the_allowed_ones() -> None:
    with pytest.raises(ValueError, match="process, thread, inline.*'fork'"):
        PlotWorker("fork")


def test_a_full_queue_makes_the_submit_wait_for_the_oldest_figure(tmp_path: Path) -> None:
    gate, returned = threading.Event(), threading.Event()
    worker = PlotWorker("thread", max_pending=1)
    worker.submit(_blocked, tmp_path / "a.png", gate)

    def second() -> None:
        worker.submit(_blocked, tmp_path / "b.png", gate)
        returned.set()

    caller = threading.Thread(target=second)
    caller.start()
    assert not returned.wait(0.5)  # one figure queued: the second submit waits for it
    gate.set()
    assert returned.wait(30) and (tmp_path / "a.png").read_text() == "drawn"
    caller.join()
    worker.close()
    assert (tmp_path / "b.png").is_file()
    with pytest.raises(ValueError, match="max_pending must be at least 1, got 0"):
        PlotWorker("thread", max_pending=0)


def test_the_process_worker_serves_a_script_without_a_main_guard_and_reports_its_death(
    tmp_path: Path,
) -> None:
    import subprocess
    import sys

    script = tmp_path / "train_like.py"  # module level, as a quick script or notebook export trains
    script.write_text(
        "from pathlib import Path\n"
        "from magaisil.plotting.worker import PlotWorker\n"
        "with PlotWorker('process') as worker:\n"
        f"    worker.submit(Path.write_text, Path({str(tmp_path / 'a.txt')!r}), 'drawn')\n"
    )
    repo = str(Path(__file__).resolve().parents[1])  # this checkout's package, as the tests import it
    subprocess.run([sys.executable, str(script)], check=True, env=os.environ | {"PYTHONPATH": repo})
    assert (tmp_path / "a.txt").read_text() == "drawn"
    worker = PlotWorker("process")
    worker.submit(os._exit, 3)  # the child dies mid-drawing
    with pytest.raises(PlotFailed, match="plot 3 not drawn: .*process exited \\(code 3\\)"):
        worker.wait()
    worker.close()
