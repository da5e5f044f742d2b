"""Task geometry: the built-in tasks, hand-checked wall offsets and mitres, validation naming the field."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from magaisil import make_env
from magaisil.envs.geometry import BUILTIN_TASKS, TaskError, load_task, project_on_polyline, task_from_dict


def straight_task(**changes: object) -> dict:
    """A 100 m straight 30 m pipe with the paper's start poses, as the parsed YAML of a task file."""
    raw = {
        "name": "straight",
        "width": 30.0,
        "centerline": [[0.0, 0.0], [100.0, 0.0]],
        "goal": [90.0, 0.0],
        "leader_start": {"position": [18.0, 0.0], "heading_deg": 0.0},
        "follower_start": {"position": [1.0, 0.0], "heading_deg": 0.0},
    }
    raw.update(changes)
    return raw


@pytest.mark.parametrize("name", BUILTIN_TASKS)
def test_builtin_tasks_load_with_the_paper_start_and_a_30_m_pipe(name: str) -> None:
    task = load_task(name)
    assert task.name == name
    assert task.width == 30.0
    assert task.leader_start.position == (18.0, 0.0) and task.follower_start.position == (1.0, 0.0)
    assert task.leader_start.heading == 0.0
    assert task.goal.tolist() == ([300.0, 0.0] if name == "task3" else [240.0, 0.0])
    # Every wall vertex is at least half a width from the centerline (mitres further out, never nearer).
    _, dist = project_on_polyline(np.concatenate([task.left_wall, task.right_wall]), task.centerline)
    assert dist.min() == pytest.approx(15.0)


def test_task1_walls_are_the_hand_mitred_offsets() -> None:
    task = load_task("task1")
    # Centerline (-60,0) (70,0) (70,50) (150,50) (150,0) (280,0): square turns left, right, right, left.
    left = [[-60, 15], [55, 15], [55, 65], [165, 65], [165, 15], [280, 15]]
    right = [[-60, -15], [85, -15], [85, 35], [135, 35], [135, -15], [280, -15]]
    np.testing.assert_allclose(task.left_wall, left, atol=1e-9)
    np.testing.assert_allclose(task.right_wall, right, atol=1e-9)
    # 5 + 5 wall segments and the cap closing the start end; the goal end is open.
    segments = task.segments
    assert segments.shape == (11, 2, 2)
    np.testing.assert_allclose(segments[-1], [[-60, 15], [-60, -15]])


def test_task3_45_degree_bend_mitre() -> None:
    task = load_task("task3")
    # A 45 deg left bend at (60, 0): the inner (left) wall vertex recedes by 15 tan(22.5 deg) along y = 15,
    # the outer one advances by as much along y = -15.
    recess = 15 * math.tan(math.radians(22.5))
    np.testing.assert_allclose(task.left_wall[1], [60 - recess, 15.0], atol=1e-9)
    np.testing.assert_allclose(task.right_wall[1], [60 + recess, -15.0], atol=1e-9)


def test_task2_obstacles_are_20_by_5_rectangles_touching_the_walls() -> None:
    task = load_task("task2")
    assert len(task.obstacles) == 6
    assert task.segments.shape == (11 + 4 * 6, 2, 2)
    first = task.obstacles[0].corners()
    np.testing.assert_allclose(first, [[50, 15], [30, 15], [30, 10], [50, 10]], atol=1e-9)
    turned = task.obstacles[1].corners()  # heading 90 deg: 20 m along y, 5 m along x, against x = 55
    np.testing.assert_allclose(turned, [[55, 35], [55, 15], [60, 15], [60, 35]], atol=1e-9)


def test_centerline_arc_length_and_point() -> None:
    task = load_task("task1")
    np.testing.assert_allclose(task.centerline_lengths, [0, 130, 180, 260, 310, 440])
    points = np.array([[18.0, 0.0], [70.0, 20.0], [240.0, 3.0]])
    np.testing.assert_allclose(task.arc_length(points), [78, 150, 400])
    point, direction = task.point_on_centerline(155.0)
    np.testing.assert_allclose(point, [70.0, 25.0])
    assert direction == pytest.approx(math.pi / 2)


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"width": 0.0}, "width"),
        ({"width": -30.0}, "width"),
        ({"centerline": [[0.0, 0.0]]}, "centerline"),
        ({"centerline": [[0.0, 0.0], [0.0, 0.0], [50.0, 0.0]]}, "centerline"),
        ({"goal": [90.0, 16.0]}, "goal"),
        ({"goal": [90.0]}, "goal"),
        ({"goal": [105.0, 0.0]}, "goal"),  # past the open end, though within 15 m of the last vertex
        ({"leader_start": {"position": [18.0, -15.5]}}, "leader_start.position"),
        ({"follower_start": {"position": [-10.0, 0.0]}}, "follower_start.position"),
        ({"follower_start": [1.0, 0.0]}, "follower_start"),
        ({"obstacles": [{"center": [50.0, 0.0], "length": 0.0, "width": 5.0}]}, "obstacles[0]"),
        ({"obstacles": [{"center": [50.0, 40.0], "length": 4.0, "width": 2.0}]}, "obstacles[0]"),
        ({"bogus": 1}, "bogus"),
    ],
)
def test_validation_errors_name_the_field(changes: dict, field: str) -> None:
    with pytest.raises(TaskError, match=f"straight.yaml: .*{field}".replace("[", r"\[").replace("]", r"\]")):
        task_from_dict(straight_task(**changes), "straight.yaml")


def test_missing_field_is_named() -> None:
    raw = straight_task()
    del raw["goal"]
    with pytest.raises(TaskError, match=r"missing field\(s\) \['goal'\]"):
        task_from_dict(raw, "straight.yaml")


@pytest.mark.parametrize(
    "centerline",
    [
        # A hairpin: two square left turns 10 m apart fold the inner (left) wall back over itself.
        [[0.0, 0.0], [100.0, 0.0], [100.0, 10.0], [0.0, 10.0]],
        # The same U-turn 20 m wide: the return leg lies inside the 30 m pipe of the outgoing one.
        [[0.0, 0.0], [100.0, 0.0], [100.0, 20.0], [0.0, 20.0]],
        # A short zig-zag: the right wall's two 60 deg mitres cross.
        [[0.0, 0.0], [60.0, 0.0], [60.0, 10.0], [70.0, 10.0], [70.0, -100.0]],
    ],
)
def test_overlapping_walls_are_rejected(centerline: list) -> None:
    with pytest.raises(TaskError, match="centerline.*wall|wall.*centerline"):
        task_from_dict(straight_task(centerline=centerline), "straight.yaml")


def test_a_u_turn_with_room_between_the_legs_is_valid() -> None:
    task = task_from_dict(straight_task(centerline=[[0.0, 0.0], [100.0, 0.0], [100.0, 40.0], [0.0, 40.0]]))
    np.testing.assert_allclose(task.left_wall, [[0, 15], [85, 15], [85, 25], [0, 25]], atol=1e-9)


def test_points_in_an_outer_mitre_corner_are_inside() -> None:
    # (73, -13) is 18.4 m from the centerline's corner (60, 0) but inside the walls' outer corner (75, -15).
    raw = straight_task(centerline=[[0.0, 0.0], [60.0, 0.0], [60.0, 80.0]], goal=[73.0, -13.0])
    task = task_from_dict(raw)
    assert task.goal.tolist() == [73.0, -13.0]


def test_sharp_bend_is_rejected() -> None:
    with pytest.raises(TaskError, match="centerline bends by more than 120 deg at vertex 1"):
        task_from_dict(straight_task(centerline=[[0.0, 0.0], [100.0, 0.0], [0.0, 1.0]]), "straight.yaml")


def test_unknown_task_name_and_missing_file() -> None:
    with pytest.raises(TaskError, match=r"unknown task 'task9'.*task1"):
        load_task("task9")
    with pytest.raises(TaskError, match="does not exist"):
        load_task("/nonexistent/dir/task.yaml")


def test_invalid_yaml_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("- just\n- a list\n")
    with pytest.raises(TaskError, match="must be a mapping"):
        load_task(bad)


def test_user_task_yaml_loads_by_path_through_make_env(tmp_path: Path) -> None:
    path = tmp_path / "my_pipe.yaml"
    raw = straight_task(centerline=[[0.0, 0.0], [60.0, 0.0], [60.0, 80.0]], goal=[60.0, 70.0])
    del raw["name"]
    path.write_text(yaml.safe_dump(raw))
    env = make_env(path)
    task = env.task
    assert task.name == "my_pipe"  # the file's stem when the file names none
    np.testing.assert_allclose(task.left_wall, [[0, 15], [45, 15], [45, 80]], atol=1e-9)
    td = env.reset()
    np.testing.assert_allclose(td["leader", "position"][0, 0].numpy(), [18.0, 0.0])
    assert make_env(str(path)).task.name == "my_pipe"
