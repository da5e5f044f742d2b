"""Sonar casters against hand-computed distances, and the fast caster against the 600-beam reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from magaisil import make_env
from magaisil.envs.config import env_config
from magaisil.envs.geometry import BUILTIN_TASKS, load_task
from magaisil.envs.sonar import (
    CASTERS,
    Caster,
    SectorCaster,
    SonarSpec,
    cast_beams,
    cast_sectors,
    make_caster,
)

SPEC = SonarSpec((math.radians(-60), math.radians(60)), sectors=6, beams=600, max_range=33.0)
STEP_DEG = 120 / 599  # beam k points at -60 + k * 120/599 deg; sector i holds beams 100 i .. 100 i + 99
PIPE = [[[-100.0, 15.0], [100.0, 15.0]], [[-100.0, -15.0], [100.0, -15.0]]]  # a straight 30 m pipe along x
CENTRED = [
    15 / math.sin(math.radians(60)),  # the outermost beams, on the detection range's edges: 17.3205
    15 / math.sin(math.radians(60 - 100 * STEP_DEG)),  # sector 1's steepest beam, -39.97 deg: 23.3521
    33.0,
    33.0,  # the inner sectors (|angle| < 20 deg) see the walls beyond 43 m: max range
    15 / math.sin(math.radians(60 - 100 * STEP_DEG)),
    15 / math.sin(math.radians(60)),
]


def cast(
    caster: str, segments: list, position: tuple[float, float] = (0.0, 0.0), heading: float = 0.0
) -> list[float]:
    seg = torch.tensor(segments, dtype=torch.float32)
    out = make_caster(caster, seg, SPEC)(torch.tensor([position]), torch.tensor([heading]))
    return out[0].tolist()


@pytest.mark.parametrize("caster", CASTERS)
def test_centred_in_a_straight_pipe(caster: str) -> None:
    assert cast(caster, PIPE) == pytest.approx(CENTRED, abs=1e-4)


@pytest.mark.parametrize("caster", CASTERS)
@pytest.mark.parametrize("task_name", BUILTIN_TASKS)
def test_every_task_starts_with_the_centred_readings(caster: str, task_name: str) -> None:
    # Both AUVs start on the centerline heading +x with at least 42 m of straight pipe ahead and no
    # obstacle in range (Task II's come after the first bend): the outermost beams read the paper's safe
    # distance 15 / sin(60 deg) = 17.32 m, which the evaluation reward is centred on.
    env = make_env(task_name, sonar={"caster": caster})
    readings = env.core.sonar_readings[0]
    assert readings.tolist() == [pytest.approx(CENTRED, abs=1e-4)] * 2
    assert env.cfg.reward.safe_distance == pytest.approx(readings[0, 0].item(), abs=0.05)


@pytest.mark.parametrize("caster", CASTERS)
def test_rotating_the_world_and_the_auv_together_changes_nothing(caster: str) -> None:
    # The same pipe turned by 90 deg (along +y) and the AUV heading +y, displaced to (5, 7).
    turned = [[[5 - 15.0, 7 - 100.0], [5 - 15.0, 7 + 100.0]], [[5 + 15.0, 7 - 100.0], [5 + 15.0, 7 + 100.0]]]
    assert cast(caster, turned, (5.0, 7.0), math.pi / 2) == pytest.approx(CENTRED, abs=1e-4)


@pytest.mark.parametrize("caster", CASTERS)
def test_sectors_run_from_starboard_to_port(caster: str) -> None:
    # 5 m off the centre to port (+y): the port wall is 10 m away, the starboard one 20 m.
    readings = cast(caster, PIPE, (0.0, 5.0))
    assert readings[5] == pytest.approx(10 / math.sin(math.radians(60)), abs=1e-4)  # 11.547
    assert readings[0] == pytest.approx(min(33.0, 20 / math.sin(math.radians(60))), abs=1e-4)  # 23.094
    assert readings[4] == pytest.approx(10 / math.sin(math.radians(60 - 100 * STEP_DEG)), abs=1e-4)  # 15.568


@pytest.mark.parametrize("caster", CASTERS)
def test_obstacle_in_one_sector_changes_only_that_sector(caster: str) -> None:
    # A 1.4 m plate whose foot lies 8 m away at -10 deg: its ends subtend -10 +/- 5.0 deg, all inside sector 2
    # (beams 200-299, -19.93 .. -0.10 deg). The closest beam is the one nearest -10 deg, k = 250 (-9.917 deg),
    # at 8 / cos(0.083 deg) = 8.0000085 m.
    foot = np.array([math.cos(math.radians(-10)), math.sin(math.radians(-10))]) * 8
    tangent = np.array([math.sin(math.radians(10)), math.cos(math.radians(10))]) * 0.7
    plate = [(foot - tangent).tolist(), (foot + tangent).tolist()]
    k = round((-10 + 60) / STEP_DEG)
    assert k == 250
    expected = list(CENTRED)
    expected[2] = 8 / math.cos(math.radians(-60 + k * STEP_DEG + 10))
    assert cast(caster, [*PIPE, plate]) == pytest.approx(expected, abs=1e-4)


@pytest.mark.parametrize("caster", CASTERS)
def test_obstacle_seen_by_its_edge_beam(caster: str) -> None:
    # A plate at x = 10 from y = 1 to 3: 5.71 .. 16.70 deg, inside sector 3 (0.10 .. 19.93 deg). Its foot
    # direction (0 deg) is outside the plate, so the nearest hitting beam is the first one above 5.71 deg.
    k = math.ceil((math.degrees(math.atan2(1, 10)) + 60) / STEP_DEG)
    expected = list(CENTRED)
    expected[3] = 10 / math.cos(math.radians(-60 + k * STEP_DEG))
    assert cast(caster, [*PIPE, [[10.0, 1.0], [10.0, 3.0]]]) == pytest.approx(expected, abs=1e-4)


@pytest.mark.parametrize("caster", CASTERS)
def test_obstacle_beyond_max_range_is_not_seen(caster: str) -> None:
    assert cast(caster, [*PIPE, [[34.0, -3.0], [34.0, 3.0]]]) == pytest.approx(CENTRED, abs=1e-4)


@pytest.mark.parametrize("caster", CASTERS)
def test_nothing_in_range_reads_max_range_everywhere(caster: str) -> None:
    far = [
        [[40.0, -50.0], [40.0, 50.0]],  # ahead, beyond 33 m
        [[-1.0, -5.0], [-1.0, 5.0]],  # right behind, outside the +/-60 deg detection range
        [[-5.0, -40.0], [5.0, -40.0]],
    ]  # abeam: the -60 deg edge beam would need 46 m
    assert cast(caster, far) == [33.0] * 6


@pytest.mark.parametrize("caster", CASTERS)
def test_plate_straddling_two_sectors(caster: str) -> None:
    # A wall across the pipe 20 m ahead: every sector sees it, the inner two straight ahead.
    wall = [[20.0, -15.0], [20.0, 15.0]]
    readings = cast(caster, [*PIPE, wall])
    inner = 20 / math.cos(math.radians(0.5 * STEP_DEG))  # beams 299 and 300 sit half a step either side of 0
    assert readings[2] == pytest.approx(inner, abs=1e-4) and readings[3] == pytest.approx(inner, abs=1e-4)
    assert readings[0] == pytest.approx(CENTRED[0], abs=1e-4)  # the side walls are still closer at +/-60 deg


def random_poses(task_name: str, n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Uniform poses inside a task's pipe: a random arc length, up to 14 m off the centerline, any heading."""
    task = load_task(task_name)
    rng = np.random.default_rng(seed)
    s = rng.uniform(0, task.centerline_lengths[-1], n)
    lateral = rng.uniform(-14, 14, n)
    points = []
    for si, li in zip(s, lateral):
        p, direction = task.point_on_centerline(float(si))
        points.append(p + li * np.array([-math.sin(direction), math.cos(direction)]))
    heading = rng.uniform(-math.pi, math.pi, n)
    return torch.tensor(np.array(points), dtype=torch.float32), torch.tensor(heading, dtype=torch.float32)


@pytest.mark.parametrize("task_name", BUILTIN_TASKS)
def test_sector_caster_matches_600_beam_reference(task_name: str) -> None:
    segments = torch.tensor(load_task(task_name).segments, dtype=torch.float32)
    position, heading = random_poses(task_name, 2000, seed=BUILTIN_TASKS.index(task_name))
    fast = cast_sectors(position, heading, segments, SPEC)
    chunks = zip(position.double().split(250), heading.double().split(250))  # small temporaries
    reference = torch.cat([cast_beams(p, h, segments.double(), SPEC) for p, h in chunks])
    assert fast.shape == reference.shape == (2000, 6)
    # The promised precision: the float32 fast caster within 1e-4 m of the float64 600-beam cast ...
    assert (fast.double() - reference).abs().max().item() < 1e-4
    # ... and the same beams: in float64 both casters agree to rounding.
    fast64 = cast_sectors(position.double(), heading.double(), segments.double(), SPEC)
    assert (fast64 - reference).abs().max().item() < 1e-9
    assert (reference < 33).float().mean() > 0.5  # the poses do see walls, the check is not vacuous


@pytest.mark.parametrize("task_name", BUILTIN_TASKS)
def test_pruned_and_dense_paths_agree(task_name: str) -> None:
    # Big batches process only the (AUV, segment) pairs within range; small ones all pairs.
    segments = torch.tensor(load_task(task_name).segments, dtype=torch.float32)
    position, heading = random_poses(task_name, 3000, seed=7)
    dense = SectorCaster(segments, SPEC, prune_above=10**9)(position, heading)
    pruned = SectorCaster(segments, SPEC, prune_above=0)(position, heading)
    assert torch.equal(dense, pruned)
    assert torch.equal(cast_sectors(position, heading, segments, SPEC), pruned)  # 3000 x S pairs: pruned


@pytest.mark.parametrize("caster", CASTERS)
def test_degenerate_poses_give_finite_readings(caster: str) -> None:
    # On a wall's line (its end point, its middle, and its extension), facing along it or across it.
    for position in [(-100.0, 15.0), (0.0, 15.0), (120.0, 15.0), (0.0, -15.0)]:
        for heading in (0.0, math.pi / 2, math.pi, -math.pi / 3):
            readings = cast(caster, PIPE, position, heading)
            assert all(0.0 <= r <= 33.0 for r in readings), (position, heading, readings)


def test_batched_leading_dims_are_kept() -> None:
    segments = torch.tensor(PIPE, dtype=torch.float32)
    position = torch.zeros(3, 2, 2)
    heading = torch.zeros(3, 2)
    for name in CASTERS:
        out = make_caster(name, segments, SPEC)(position, heading)
        assert out.shape == (3, 2, 6)
        assert out[1, 1].tolist() == pytest.approx(CENTRED, abs=1e-4)


def test_spec_validation() -> None:
    with pytest.raises(ValueError, match="multiple of sonar.sectors"):
        SonarSpec((-1.0, 1.0), sectors=6, beams=100, max_range=33.0)
    with pytest.raises(ValueError, match="fov"):
        SonarSpec((-2.0, 2.0), sectors=6, beams=600, max_range=33.0)
    with pytest.raises(ValueError, match="max_range"):
        SonarSpec((-1.0, 1.0), sectors=6, beams=600, max_range=0.0)


def test_one_registry_of_casters_checked_by_the_env_config() -> None:
    assert sorted(CASTERS) == ["beams", "sector"]
    segments = torch.tensor(PIPE, dtype=torch.float32)
    for name in CASTERS:
        caster: Caster = make_caster(name, segments, SPEC)
        assert caster.spec is SPEC and len(caster.segs) == 2
        flat = caster.readings(torch.zeros(1, 2), torch.zeros(1))
        assert flat.tolist() == [pytest.approx(CENTRED, abs=1e-4)]
    with pytest.raises(ValueError, match=r"^sonar.caster must be one of \['beams', 'sector'\], got 'rays'$"):
        make_caster("rays", segments, SPEC)
    with pytest.raises(
        ValueError, match=r"^env.sonar.caster must be one of \['beams', 'sector'\], got 'rays'$"
    ):
        env_config({"sonar": {"caster": "rays"}})
