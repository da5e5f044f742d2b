"""Nomoto dynamics against hand-computed kinematics: straight runs, yaw response, steady turning radius."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from magaisil.envs.config import env_config
from magaisil.envs.dynamics import NomotoDynamics

U, K, T = 1.5, 0.3, 1.0  # conf/env/default.yaml: surge speed, Nomoto gain and time constant
ACTIONS = {"turn_left_1": 0, "turn_left_2": 1, "go_straight": 2, "turn_right_1": 3, "turn_right_2": 4}


def run(action: int, steps: int, heading: float = 0.0, **overrides: object) -> tuple[np.ndarray, np.ndarray]:
    """Positions [steps + 1, 2] and headings [steps + 1] of one AUV from (0, 0) at rest (float32)."""
    dyn = NomotoDynamics(env_config(overrides or None))
    pos, head, rate = torch.zeros(1, 2), torch.tensor([heading]), torch.zeros(1)
    act = torch.tensor([action])
    positions, headings = [pos[0].clone()], [head[0].clone()]
    for _ in range(steps):
        pos, head, rate = dyn.step(pos, head, rate, act)
        positions.append(pos[0].clone())
        headings.append(head[0].clone())
    return torch.stack(positions).numpy(), torch.stack(headings).numpy()


def test_go_straight_moves_surge_speed_times_dt_per_step() -> None:
    pos, head = run(ACTIONS["go_straight"], 10)
    np.testing.assert_array_equal(pos[:, 0], 1.5 * np.arange(11))  # exact in float32
    np.testing.assert_array_equal(pos[:, 1], 0.0)
    np.testing.assert_allclose(head, 0.0)


def test_go_straight_follows_the_heading_and_dt() -> None:
    pos, _ = run(ACTIONS["go_straight"], 4, heading=math.radians(30), dt=0.5)
    step = 1.5 * 0.5
    expected = [4 * step * math.cos(math.radians(30)), 4 * step * math.sin(math.radians(30))]
    np.testing.assert_allclose(pos[-1], expected, rtol=1e-6)


def test_first_order_yaw_response_after_one_step() -> None:
    dyn = NomotoDynamics(env_config())
    action = torch.tensor([ACTIONS["turn_left_2"]])
    pos, head, rate = dyn.step(torch.zeros(1, 2), torch.zeros(1), torch.zeros(1), action)
    r_ss = K * math.radians(20)  # steady yaw rate K * delta = 0.10472 rad/s
    # T dr/dt + r = K delta from rest: r(t) = r_ss (1 - exp(-t/T)), heading = r_ss (t - T (1 - exp(-t/T))).
    assert rate.item() == pytest.approx(r_ss * (1 - math.exp(-1)), rel=1e-5)  # 0.066196
    assert head.item() == pytest.approx(r_ss * (1 - (1 - math.exp(-1))), rel=1e-5)  # 0.038524
    # The path is an arc of length U dt = 1.5 m bending by 0.0385 rad: its chord is shorter by ~theta^2/24.
    assert pos.norm().item() == pytest.approx(1.5, rel=1e-4)
    assert pos[0, 1].item() > 0


@pytest.mark.parametrize(
    ("action", "sign"),
    [("turn_left_1", 1), ("turn_left_2", 1), ("go_straight", 0), ("turn_right_1", -1), ("turn_right_2", -1)],
)
def test_turn_direction_signs(action: str, sign: int) -> None:
    pos, head = run(ACTIONS[action], 5)
    assert np.sign(head[-1]) == sign  # left turns increase the heading (counter-clockwise)
    assert np.sign(round(float(pos[-1, 1]), 6)) == sign  # and move the AUV to port (+y when heading +x)


def test_stronger_rudder_turns_faster() -> None:
    _, head1 = run(ACTIONS["turn_left_1"], 5)
    _, head2 = run(ACTIONS["turn_left_2"], 5)
    assert head2[-1] / head1[-1] == pytest.approx(20 / 14, rel=1e-5)  # linear in the rudder angle


def fit_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares circle through points (N, 2): x^2 + y^2 = 2 a x + 2 b y + c."""
    a = np.column_stack([2 * points, np.ones(len(points))])
    sol, *_ = np.linalg.lstsq(a, (points**2).sum(1), rcond=None)
    center = sol[:2]
    return center, float(np.sqrt(sol[2] + center @ center))


def test_steady_turning_radius_is_u_over_k_delta() -> None:
    expected = U / (K * math.radians(20))  # 1.5 / (0.3 * 0.349066) = 14.3239 m
    pos, head = run(ACTIONS["turn_left_2"], 200)
    steady = pos[20:]  # the yaw rate has settled after ~20 T
    center, radius = fit_circle(steady)
    assert radius == pytest.approx(expected, rel=0.01)
    diameter = np.linalg.norm(steady[:, None] - steady[None], axis=-1).max()
    assert diameter == pytest.approx(2 * expected, rel=0.01)
    # A left turn circles counter-clockwise around a centre to port of the start (x ~ lag, y > 0).
    assert center[1] > 0
    assert np.all(np.abs(head) <= math.pi)  # headings stay wrapped


def test_turn_right_1_radius() -> None:
    expected = U / (K * math.radians(14))  # 20.463 m
    pos, _ = run(ACTIONS["turn_right_1"], 200)
    center, radius = fit_circle(pos[20:])
    assert radius == pytest.approx(expected, rel=0.01)
    assert center[1] < 0


def test_current_drifts_the_auv() -> None:
    dyn = NomotoDynamics(env_config({"disturbance": {"current_velocity": [0.0, 0.2]}}))
    pos, _, _ = dyn.step(
        torch.zeros(1, 2),
        torch.zeros(1),
        torch.zeros(1),
        torch.tensor([2]),
        current=torch.tensor([[0.0, 0.2]]),
    )
    np.testing.assert_allclose(pos.numpy(), [[1.5, 0.2]], atol=1e-6)  # 1 s of 0.2 m/s cross current


def test_batched_shapes_broadcast() -> None:
    dyn = NomotoDynamics(env_config())
    pos, head, rate = dyn.step(
        torch.zeros(3, 2, 2), torch.zeros(3, 2), torch.zeros(3, 2), torch.tensor([[1, 4]] * 3)
    )
    assert pos.shape == (3, 2, 2) and head.shape == (3, 2) and rate.shape == (3, 2)
    assert torch.allclose(head[:, 0], -head[:, 1])
