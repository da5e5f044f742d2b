"""magaisil.envs.render: env frames (size, content, each task's background, the course line), the same
from several threads."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from matplotlib.colors import to_rgb

from magaisil.envs import render
from magaisil.envs.geometry import Task, load_task
from magaisil.envs.render import render_frame


@pytest.fixture(scope="module")
def task1() -> Task:
    return load_task("task1")


@pytest.fixture(scope="module")
def task2() -> Task:
    return load_task("task2")


def test_render_frame_shape_and_content(task1: Task, task2: Task) -> None:
    positions, headings = np.array([[18.0, 0.0], [0.0, 0.0]]), np.zeros(2)
    frame = render_frame(task1, positions, headings)
    assert frame.shape == (360, 480, 3) and frame.dtype == np.uint8
    assert render_frame(task1, positions, headings, width=333, height=211).shape == (211, 333, 3)
    moved = render_frame(task1, positions + [60.0, 0.0], headings)
    assert np.abs(frame.astype(int) - moved).sum(axis=-1).astype(bool).sum() > 50
    turned = render_frame(task1, positions, np.array([np.pi / 2, 0.0]))
    assert not np.array_equal(frame, turned)
    orange, blue = np.array(to_rgb("tab:orange")) * 255, np.array(to_rgb("tab:blue")) * 255

    def count(img: np.ndarray, color: np.ndarray) -> int:
        return int((np.abs(img - color).max(axis=-1) < 6).sum())

    assert count(frame, orange) > 10 and count(frame, blue) > 10
    assert count(render_frame(task1, positions[:1], headings[:1]), blue) == 0
    # Each task keeps its own background: task2's obstacles appear only in task2 frames.
    frame2 = render_frame(task2, positions, headings)
    grey = np.array(to_rgb("0.6")) * 255
    assert count(frame, grey) == 0 and count(frame2, grey) > 20
    np.testing.assert_array_equal(render_frame(task1, positions, headings), frame)


def test_render_frame_threads_agree_and_rejects_bad_input(task1: Task) -> None:
    positions = [np.array([[18.0 + 10 * k, 0.0], [0.0 + 10 * k, 0.0]]) for k in range(8)]
    serial = [render_frame(task1, p, np.zeros(2)) for p in positions]
    results: dict[int, np.ndarray] = {}

    def work(k: int) -> None:
        results[k] = render_frame(task1, positions[k], np.zeros(2))

    threads = [threading.Thread(target=work, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k in range(8):
        np.testing.assert_array_equal(results[k], serial[k])
    with pytest.raises(ValueError, match="same AUVs"):
        render_frame(task1, np.zeros((2, 2)), np.zeros(3))
    assert len(render._frame_cache) <= render._FRAME_CACHE_SIZE


def test_render_frame_draws_the_course_line() -> None:
    task = load_task("task1")
    pos, head = np.array([[20.0, 0.0]]), np.array([0.0])
    plain = render_frame(task, pos, head)
    skid = render_frame(task, pos, head, courses=np.array([0.5]))
    assert (plain != skid).any()
    with pytest.raises(ValueError, match="courses"):
        render_frame(task, pos, head, courses=np.array([0.1, 0.2]))
