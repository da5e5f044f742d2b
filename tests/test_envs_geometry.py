"""Task geometry: the built-in tasks, hand-checked wall offsets and mitres, validation naming the field."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from magaisil import make_env
from magaisil.envs.geometry import (
    BUILTIN_TASKS,
    Task,
    TaskError,
    load_task,
    project_on_polyline,
    task_from_dict,
)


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
    assert all((o.length, o.width) == (20.0, 5.0) for o in task.obstacles)
    first = task.obstacles[0].corners()  # heading 90 deg: 20 m along y, 5 m along x, against x = 55
    np.testing.assert_allclose(first, [[55, 45], [55, 25], [60, 25], [60, 45]], atol=1e-9)
    for k, o in enumerate(task.obstacles):  # one long side on a wall: two corners on it, two 5 m inside
        _, to_wall = project_on_polyline(o.corners(), task.centerline)
        assert sorted(np.round(to_wall, 9).tolist()) == [10.0, 10.0, 15.0, 15.0], k


def test_task2_obstacles_come_after_the_first_bend() -> None:
    task = load_task("task2")
    first_bend = task.centerline_lengths[1]  # 130 m, the turn at (70, 0)
    start = [float(task.arc_length(o.corners()).min()) for o in task.obstacles]
    assert start == sorted(start) and min(start) == pytest.approx(first_bend + 25)  # 25 m into the 2nd leg
    assert (
        max(float(task.arc_length(o.corners()).max()) for o in task.obstacles)
        < task.arc_length(task.goal[None])[0]
    )  # all met before the goal


def _segment_distance(p: np.ndarray, q: np.ndarray) -> float:
    """Shortest distance between two non-crossing segments (2, 2): from an end point of one to the other."""

    def point_to(x: np.ndarray, s: np.ndarray) -> float:
        d = s[1] - s[0]
        t = np.clip((x - s[0]) @ d / (d @ d), 0.0, 1.0)
        return float(np.linalg.norm(x - s[0] - t * d))

    return min(point_to(p[0], q), point_to(p[1], q), point_to(q[0], p), point_to(q[1], p))


def narrowest_passage(task: Task) -> float:
    """The pipe's minimum width: the shortest distance between everything on its left and on its right.

    Each obstacle joins the side whose wall it touches; the start cap, which joins both walls, is left out.
    """
    n_left = len(task.left_wall) - 1
    left, right = [task.wall_segments[:n_left]], [task.wall_segments[n_left:-1]]
    for o in task.obstacles:
        corners = o.corners()
        edges = np.stack([corners, np.roll(corners, -1, axis=0)], axis=1)
        gap = [min(_segment_distance(e, w) for e in edges for w in side[0]) for side in (left, right)]
        (left if gap[0] < gap[1] else right).append(edges)
    return min(_segment_distance(a, b) for a in np.concatenate(left) for b in np.concatenate(right))


@pytest.mark.parametrize(("name", "width"), [("task1", 30.0), ("task2", 25.0), ("task3", 30.0)])
def test_the_pipe_is_never_narrower_than_its_file_says(name: str, width: float) -> None:
    # Task II: one obstacle narrows the pipe to 25 m; two facing each other would leave 20 m.
    assert narrowest_passage(load_task(name)) == pytest.approx(width, abs=1e-9)


def test_narrowest_passage_sees_two_facing_obstacles() -> None:
    one = {"center": [50.0, 12.5], "length": 20.0, "width": 5.0}
    assert narrowest_passage(task_from_dict(straight_task(obstacles=[one]))) == pytest.approx(25.0)
    facing = {"center": [60.0, -12.5], "length": 20.0, "width": 5.0}  # overlaps the first by 10 m
    assert narrowest_passage(task_from_dict(straight_task(obstacles=[one, facing]))) == pytest.approx(20.0)
    diagonal = {"center": [85.0, -12.5], "length": 20.0, "width": 5.0}  # 15 m along, 20 m across
    assert narrowest_passage(task_from_dict(straight_task(obstacles=[one, diagonal]))) == pytest.approx(25.0)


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
