"""Task geometry: a pipe (centerline polyline + width, mitred walls) with rectangular obstacles.

A task is a YAML file (built-ins under ``conf/task/``). :func:`load_task` validates it and turns it into
a :class:`Task` holding plain numpy arrays; the physics core moves the segment array to its device once.
Every validation error names the offending field, so a user writing a task sees what to fix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
TASK_DIR = CONF_DIR / "task"
BUILTIN_TASKS = ("task1", "task2", "task3")


class TaskError(ValueError):
    """A task file that does not describe a valid pipe."""


@dataclass(frozen=True)
class Pose:
    position: tuple[float, float]
    heading: float  # rad, world frame, counter-clockwise from +x


@dataclass(frozen=True)
class Obstacle:
    center: tuple[float, float]
    length: float
    width: float
    heading: float  # rad

    def corners(self) -> np.ndarray:
        """The rectangle's 4 corners, counter-clockwise, shape (4, 2)."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=np.float64)
        half = signs * [self.length / 2, self.width / 2]
        rot = np.array([[c, -s], [s, c]])
        return half @ rot.T + np.asarray(self.center)


@dataclass(frozen=True)
class Task:
    """A validated task; arrays are float64 numpy, world frame, metres."""

    name: str
    width: float
    centerline: np.ndarray  # (P, 2)
    goal: np.ndarray  # (2,)
    leader_start: Pose
    follower_start: Pose
    obstacles: tuple[Obstacle, ...]
    left_wall: np.ndarray = field(repr=False)  # (P, 2), left of the direction of travel
    right_wall: np.ndarray = field(repr=False)  # (P, 2)

    @property
    def wall_segments(self) -> np.ndarray:
        """Pipe walls plus the cap closing the start end, shape (S_w, 2, 2)."""
        left = np.stack([self.left_wall[:-1], self.left_wall[1:]], axis=1)
        right = np.stack([self.right_wall[:-1], self.right_wall[1:]], axis=1)
        cap = np.stack([self.left_wall[0], self.right_wall[0]])[None]
        return np.concatenate([left, right, cap])

    @property
    def obstacle_segments(self) -> np.ndarray:
        """The 4 edges of every obstacle, shape (4 * n_obstacles, 2, 2)."""
        if not self.obstacles:
            return np.zeros((0, 2, 2))
        edges = [np.stack([c, np.roll(c, -1, axis=0)], axis=1) for c in (o.corners() for o in self.obstacles)]
        return np.concatenate(edges)

    @property
    def segments(self) -> np.ndarray:
        """Everything the sonar and the hull can hit, shape (S, 2, 2)."""
        return np.concatenate([self.wall_segments, self.obstacle_segments])

    @property
    def centerline_lengths(self) -> np.ndarray:
        """Cumulative arc length at each centerline vertex, shape (P,)."""
        seg = np.linalg.norm(np.diff(self.centerline, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(seg)])

    def arc_length(self, points: np.ndarray) -> np.ndarray:
        """Arc length along the centerline of the projection of ``points`` (N, 2)."""
        s, _ = project_on_polyline(np.asarray(points, dtype=np.float64), self.centerline)
        return s

    def point_on_centerline(self, s: float) -> tuple[np.ndarray, float]:
        """Position and direction (rad) of the centerline at arc length ``s``."""
        cum = self.centerline_lengths
        i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(cum) - 2))
        a, b = self.centerline[i], self.centerline[i + 1]
        t = (s - cum[i]) / (cum[i + 1] - cum[i])
        d = b - a
        return a + t * d, math.atan2(d[1], d[0])


def project_on_polyline(points: np.ndarray, polyline: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Arc length of the closest point on ``polyline`` and the distance to it, for each of ``points``."""
    a, b = polyline[:-1], polyline[1:]
    d = b - a
    seg_len = np.linalg.norm(d, axis=1)
    rel = points[:, None, :] - a[None]
    t = np.clip((rel * d[None]).sum(-1) / (seg_len**2)[None], 0.0, 1.0)
    closest = a[None] + t[..., None] * d[None]
    dist = np.linalg.norm(points[:, None, :] - closest, axis=-1)
    i = dist.argmin(axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    rows = np.arange(len(points))
    return cum[i] + t[rows, i] * seg_len[i], dist[rows, i]


def _offset_polyline(centerline: np.ndarray, offset: float) -> np.ndarray:
    """Offset a polyline to its left by ``offset`` (negative: right), mitring interior vertices."""
    d = np.diff(centerline, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    normals = np.stack([-d[:, 1], d[:, 0]], axis=1)
    out = np.empty_like(centerline)
    out[0] = centerline[0] + offset * normals[0]
    out[-1] = centerline[-1] + offset * normals[-1]
    for k in range(1, len(centerline) - 1):
        bis = normals[k - 1] + normals[k]
        bis /= np.linalg.norm(bis)
        cos_half = float(bis @ normals[k])
        out[k] = centerline[k] + offset * bis / cos_half
    return out


def _segments_intersect(p1: np.ndarray, p2: np.ndarray, q1: np.ndarray, q2: np.ndarray) -> bool:
    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    d1, d2 = cross(q1, q2, p1), cross(q1, q2, p2)
    d3, d4 = cross(p1, p2, q1), cross(p1, p2, q2)
    return (d1 * d2 < 0) and (d3 * d4 < 0)


def _polyline_self_intersects(poly: np.ndarray) -> bool:
    n = len(poly) - 1
    return any(
        _segments_intersect(poly[i], poly[i + 1], poly[j], poly[j + 1])
        for i in range(n)
        for j in range(i + 2, n)
    )


def _polylines_intersect(a: np.ndarray, b: np.ndarray) -> bool:
    return any(
        _segments_intersect(a[i], a[i + 1], b[j], b[j + 1])
        for i in range(len(a) - 1)
        for j in range(len(b) - 1)
    )


def _vec2(raw: Any, field_name: str, source: str) -> np.ndarray:
    try:
        arr = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        arr = np.empty(0)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise TaskError(f"{source}: {field_name} must be a point [x, y] of finite numbers, got {raw!r}")
    return arr


def _pose(raw: Any, field_name: str, source: str) -> Pose:
    if not isinstance(raw, dict) or "position" not in raw:
        raise TaskError(
            f"{source}: {field_name} must be a mapping with 'position' [x, y] and 'heading_deg', got {raw!r}"
        )
    pos = _vec2(raw["position"], f"{field_name}.position", source)
    return Pose((float(pos[0]), float(pos[1])), math.radians(float(raw.get("heading_deg", 0.0))))


def _inside_polygon(point: np.ndarray, polygon: np.ndarray) -> bool:
    """Even-odd ray casting: whether ``point`` lies inside the simple closed ``polygon`` (V, 2).

    The pipe is the polygon of its walls, closed at both ends, so a point behind the start cap or past the
    open end is outside although it may lie within half a width of the centerline's end points.
    """
    x, y = float(point[0]), float(point[1])
    a, b = polygon, np.roll(polygon, -1, axis=0)
    straddle = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return bool(np.count_nonzero(straddle & (x < x_cross)) % 2)


def _folded_segment(wall: np.ndarray, directions: np.ndarray) -> int | None:
    """Index of the first wall segment running against its centerline segment, if any.

    On the inside of a bend the mitred vertex recedes by ``width/2 * tan(turn/2)``; when two bends eat up
    more than a centerline segment's length the wall segment flips direction and the pipe folds over itself
    (a hairpin), which no proper-crossing test between wall segments sees.
    """
    along = (np.diff(wall, axis=0) * directions).sum(-1)
    folded = np.flatnonzero(along <= 0)
    return int(folded[0]) if folded.size else None


def task_from_dict(raw: dict[str, Any], source: str = "<dict>") -> Task:
    """Validate a task mapping (the parsed YAML) and build the :class:`Task`."""
    allowed = {"name", "width", "centerline", "goal", "leader_start", "follower_start", "obstacles"}
    unknown = set(raw) - allowed
    if unknown:
        raise TaskError(f"{source}: unknown field(s) {sorted(unknown)}; allowed fields are {sorted(allowed)}")
    missing = {"width", "centerline", "goal", "leader_start", "follower_start"} - set(raw)
    if missing:
        raise TaskError(f"{source}: missing field(s) {sorted(missing)}")
    width = float(raw["width"])
    if not width > 0:
        raise TaskError(f"{source}: width must be > 0 m, got {raw['width']!r}")
    centerline = np.asarray(raw["centerline"], dtype=np.float64)
    if centerline.ndim != 2 or centerline.shape[1] != 2 or len(centerline) < 2:
        raise TaskError(f"{source}: centerline must be a list of at least two [x, y] points")
    seg_len = np.linalg.norm(np.diff(centerline, axis=0), axis=1)
    if np.any(seg_len <= 0):
        k = int(seg_len.argmin())
        raise TaskError(f"{source}: centerline has repeated consecutive points (index {k})")
    d = np.diff(centerline, axis=0) / seg_len[:, None]
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    turn = np.abs(np.arctan2(cross, (d[:-1] * d[1:]).sum(-1)))
    if np.any(turn >= math.radians(120)):
        raise TaskError(f"{source}: centerline bends by more than 120 deg at vertex {int(turn.argmax()) + 1}")
    left = _offset_polyline(centerline, width / 2)
    right = _offset_polyline(centerline, -width / 2)
    for wall, side in ((left, "left"), (right, "right")):
        k = _folded_segment(wall, d)
        if k is not None:
            a, b = centerline[k].tolist(), centerline[k + 1].tolist()
            raise TaskError(
                f"{source}: centerline segment {k} ({a} -> {b}) is too short for the bends at its ends: "
                f"the {side} wall folds back and the walls overlap; lengthen the centerline segments or "
                "widen bends"
            )
        if _polyline_self_intersects(wall):
            raise TaskError(
                f"{source}: the {side} wall overlaps itself; lengthen the centerline segments or widen bends"
            )
    if _polylines_intersect(left, right):
        raise TaskError(f"{source}: the left and right walls overlap; lengthen the centerline segments")

    obstacles = []
    for k, o in enumerate(raw.get("obstacles") or []):
        name = f"obstacles[{k}]"
        if not isinstance(o, dict) or not {"center", "length", "width"} <= set(o):
            raise TaskError(f"{source}: {name} needs center, length, width (and heading_deg), got {o!r}")
        if float(o["length"]) <= 0 or float(o["width"]) <= 0:
            raise TaskError(f"{source}: {name} length and width must be > 0")
        c = _vec2(o["center"], f"{name}.center", source)
        obstacles.append(
            Obstacle(
                (float(c[0]), float(c[1])),
                float(o["length"]),
                float(o["width"]),
                math.radians(float(o.get("heading_deg", 0.0))),
            )
        )

    pipe = np.concatenate([left, right[::-1]])

    def inside(p: np.ndarray) -> bool:
        return _inside_polygon(p, pipe)

    goal = _vec2(raw["goal"], "goal", source)
    leader = _pose(raw["leader_start"], "leader_start", source)
    follower = _pose(raw["follower_start"], "follower_start", source)
    for p, name in (
        (goal, "goal"),
        (np.asarray(leader.position), "leader_start.position"),
        (np.asarray(follower.position), "follower_start.position"),
    ):
        if not inside(p):
            raise TaskError(f"{source}: {name} {p.tolist()} lies outside the pipe's walls (width {width} m)")
    for k, o in enumerate(obstacles):
        if not any(inside(c) for c in o.corners()):
            raise TaskError(f"{source}: obstacles[{k}] lies entirely outside the pipe")
    return Task(
        name=str(raw.get("name", Path(source).stem)),
        width=width,
        centerline=centerline,
        goal=goal,
        leader_start=leader,
        follower_start=follower,
        obstacles=tuple(obstacles),
        left_wall=left,
        right_wall=right,
    )


def load_task(task: str | Path) -> Task:
    """Load a built-in task by name (``task1``..``task3``) or a task YAML file by path."""
    path = Path(task)
    if str(task) in BUILTIN_TASKS or (not path.suffix and not path.exists()):
        path = TASK_DIR / f"{task}.yaml"
        if not path.exists():
            raise TaskError(
                f"unknown task {task!r}: use one of {list(BUILTIN_TASKS)} or the path of a task YAML"
            )
    if not path.exists():
        raise TaskError(f"task file {str(path)!r} does not exist")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise TaskError(f"{path}: not valid YAML ({err})") from err
    if not isinstance(raw, dict):
        raise TaskError(f"{path}: a task file must be a mapping of fields")
    return task_from_dict(raw, str(path))
