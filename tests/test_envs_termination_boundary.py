"""Paper rule 3's boundary in float32: |a_F| = 60 degrees ends the episode (``>=``), below it does not.

The rule compares the sensed a_F with ``cfg.max_heading_deviation`` as float32 tensors, so the boundary is
the float32 nearest pi / 3. The first test reaches it through the public step (a heading of exactly that
value, the leader dead ahead on the x-axis, senses a_F equal to it to the bit); the second feeds the rule
a_F one float32 step either side of it, which the sensing's angle wrap cannot produce.
"""

from __future__ import annotations

import math

import torch

from magaisil.envs.config import env_config
from magaisil.envs.core import END_REASONS, FormationCore
from magaisil.envs.geometry import load_task

GO_STRAIGHT = 2
LIMIT = torch.tensor(math.pi / 3, dtype=torch.float32)  # 1.0471975803375244
ZERO = torch.tensor(0.0)


def core(num_envs: int) -> FormationCore:
    c = FormationCore(load_task("task1"), env_config(), num_envs)
    assert c._max_deviation.item() == LIMIT.item()  # the rule's threshold is this float32
    return c


def step_with_headings(headings: list[float]) -> tuple[list[float], list[str]]:
    """One go_straight step from rest of env i with leader (40, 0) and follower (20, 0) both heading
    ``headings[i]``: both move by the same vector, the bearing stays 0 and a_F is the heading, wrapped."""
    c = core(len(headings))
    b = len(headings)
    c.position = torch.tensor([[[40.0, 0.0], [20.0, 0.0]]] * b)
    c.heading = torch.tensor(headings, dtype=torch.float32)[:, None].expand(b, 2).clone()
    c.yaw_rate = torch.zeros(b, 2)
    out = c.step(torch.full((b, 2), GO_STRAIGHT))
    return out.follower_obs[:, 0, 1].tolist(), [END_REASONS[i] for i in out.end_reason.tolist()]


def test_exactly_60_degrees_ends_the_episode_through_the_public_step() -> None:
    below = LIMIT
    for _ in range(3):  # the wrap maps headings within 2 ulps of the limit onto it; 3 below, it falls below
        below = torch.nextafter(below, ZERO)
    a_f, reasons = step_with_headings([LIMIT.item(), -LIMIT.item(), below.item(), -below.item()])
    assert a_f[0] == LIMIT.item() and a_f[1] == -LIMIT.item()  # the boundary itself, to the bit
    assert LIMIT.item() - 5e-7 < a_f[2] < LIMIT.item() and -LIMIT.item() < a_f[3] < -LIMIT.item() + 5e-7
    assert reasons == ["heading_deviation", "heading_deviation", "running", "running"]


def test_one_float32_step_below_60_degrees_runs_on() -> None:
    """The rule itself, fed a_F at the limit and one float32 step inside it (the sensing's a_F replaced)."""
    inside = torch.nextafter(LIMIT, ZERO)
    a_f = torch.stack([LIMIT, -LIMIT, inside, -inside])[:, None]  # [B, N] with N = 1
    c = core(4)
    sense = c._sense

    def fixed(position: torch.Tensor, heading: torch.Tensor) -> tuple[torch.Tensor, ...]:
        sonar, g, _, distance = sense(position, heading)
        return sonar, g, a_f, distance

    c._sense = fixed  # type: ignore[method-assign]
    out = c.step(torch.full((4, 2), GO_STRAIGHT))  # from the start poses: nothing else ends it
    assert c.heading_deviation[:, 0].tolist() == a_f[:, 0].tolist()
    assert [END_REASONS[i] for i in out.end_reason.tolist()] == [
        "heading_deviation",
        "heading_deviation",
        "running",
        "running",
    ]
    assert out.terminated.tolist() == [True, True, False, False]
