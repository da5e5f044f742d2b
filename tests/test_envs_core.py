"""The batched core: follower observations, every termination rule, rewards, partial reset, more followers.

States are set by writing ``core.position`` / ``core.heading`` and stepping once with go_straight from rest,
which moves every AUV 1.5 m along its heading; expected values are computed by hand from those poses.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from magaisil.envs.config import env_config
from magaisil.envs.core import END_REASONS, FormationCore, StepOutput, wrap_angle
from magaisil.envs.experts import PipeExpert, load_expert_config
from magaisil.envs.geometry import TaskError, load_task

GO_STRAIGHT = 2
SAFE = 15 / math.sin(math.radians(60))  # 17.3205: the sonar minimum centred in a 30 m pipe, heading along it


def make_core(num_envs: int = 1, task: str = "task1", **overrides: object) -> FormationCore:
    return FormationCore(load_task(task), env_config(overrides or None), num_envs)


def place(core: FormationCore, *poses: tuple[float, float, float]) -> StepOutput:
    """Put every env's AUVs at (x, y, heading) poses (leader first), at rest, and step once going straight."""
    b = core.num_envs
    core.position = torch.tensor([[p[:2] for p in poses]] * b, dtype=torch.float32)
    core.heading = torch.tensor([[p[2] for p in poses]] * b, dtype=torch.float32)
    core.yaw_rate = torch.zeros(b, len(poses))
    return core.step(torch.full((b, len(poses)), GO_STRAIGHT))


def moved(x: float, y: float, heading: float) -> tuple[float, float]:
    """Where go_straight from rest puts an AUV after one 1 s step."""
    return x + 1.5 * math.cos(heading), y + 1.5 * math.sin(heading)


def reason(out: StepOutput, env: int = 0) -> str:
    return END_REASONS[int(out.end_reason[env])]


def leader_wall_distance(out: StepOutput) -> float:
    return min(out.leader_obs[0, 0].tolist())


# --- observations ------------------------------------------------------------------------------------
def test_start_observation_is_the_centred_pipe() -> None:
    core = make_core()
    assert core.position[0].tolist() == [[18.0, 0.0], [1.0, 0.0]]
    sector_1 = 15 / math.sin(math.radians(60 - 100 * 120 / 599))  # 23.3521
    expected = [SAFE, sector_1, 33.0, 33.0, sector_1, SAFE]
    assert core.leader_obs.shape == (1, 1, 6) and core.follower_obs.shape == (1, 1, 8)
    assert core.leader_obs[0, 0].tolist() == pytest.approx(expected, abs=1e-4)
    assert core.follower_obs[0, 0].tolist() == pytest.approx([17.0, 0.0, *expected], abs=1e-4)
    assert core.wall_distance[0].tolist() == pytest.approx([SAFE, SAFE], abs=1e-5)


def test_heading_straight_at_the_leader_gives_zero_deviation() -> None:
    out = place(make_core(), (40.0, 0.0, 0.0), (20.0, 0.0, 0.0))
    g, a = out.follower_obs[0, 0, :2].tolist()
    assert g == pytest.approx(20.0) and a == 0.0


def test_deviation_is_positive_when_the_follower_turns_left() -> None:
    # Same heading for both: both move by the same 1.5 m, so the leader stays at (20, 0) from the follower.
    out = place(make_core(), (40.0, 0.0, 0.3), (20.0, 0.0, 0.3))
    assert out.follower_obs[0, 0, 1].item() == pytest.approx(0.3, abs=1e-6)
    out = place(make_core(), (40.0, 0.0, -0.3), (20.0, 0.0, -0.3))
    assert out.follower_obs[0, 0, 1].item() == pytest.approx(-0.3, abs=1e-6)


def test_leader_off_the_bow_hand_computed() -> None:
    # The leader 12 m ahead and 5 m to port: g_F = 13, bearing atan2(5, 12) = 0.39479, a_F = 0.1 - 0.39479.
    out = place(make_core(), (32.0, 5.0, 0.1), (20.0, 0.0, 0.1))
    g, a = out.follower_obs[0, 0, :2].tolist()
    assert g == pytest.approx(13.0, abs=1e-5)
    assert a == pytest.approx(0.1 - math.atan2(5, 12), abs=1e-6)
    assert out.follower_obs.shape == (1, 1, 8)


def test_deviation_wraps_to_minus_pi_pi() -> None:
    # Heading 3.0 with the leader behind and slightly to starboard (bearing -3.0): 6.0 wraps to 6.0 - 2 pi.
    lx, ly = 20.0 + 10 * math.cos(-3.0), 10 * math.sin(-3.0)
    out = place(make_core(), (lx, ly, 3.0), (20.0, 0.0, 3.0))
    assert out.follower_obs[0, 0, 1].item() == pytest.approx(6.0 - 2 * math.pi, abs=1e-5)  # -0.2832


def test_wrap_angle_range_is_half_open_at_minus_pi() -> None:
    x = torch.tensor([math.pi, -math.pi, 3 * math.pi, 0.5, -0.5 - 2 * math.pi], dtype=torch.float64)
    assert wrap_angle(x).tolist() == pytest.approx([math.pi, math.pi, math.pi, 0.5, -0.5])


# --- termination ------------------------------------------------------------------------------------
def test_start_runs_and_steps_count() -> None:
    core = make_core()
    out = core.step(torch.full((1, 2), GO_STRAIGHT))
    assert reason(out) == "running"
    assert not out.terminated.item() and not out.truncated.item() and not out.success.item()
    assert core.steps.tolist() == [1]
    assert core.position[0].tolist() == [[19.5, 0.0], [2.5, 0.0]]


def test_leader_wall() -> None:
    # Leader heading 60 deg at the port wall (y = 15): after the step it is 15 - 13.299 = 1.70 m from it,
    # seen by the beam at +30 deg (straight at the wall): d_L = 1.70 <= 2, yet the hull (1 m) is clear.
    _, ly = moved(30.0, 12.0, math.pi / 3)
    out = place(make_core(), (30.0, 12.0, math.pi / 3), (12.0, 0.0, 0.0))
    assert leader_wall_distance(out) == pytest.approx(15 - ly, abs=1e-4)
    assert reason(out) == "leader_wall"
    assert out.terminated.item() and not out.truncated.item() and not out.success.item()


def test_the_wall_limit_is_inclusive() -> None:
    """Paper rule 1 is d_L <= 2: a leader exactly at the limit ends there, at a limit just below it not."""
    pose = [(30.0, 12.0, math.pi / 3), (12.0, 0.0, 0.0)]
    d = leader_wall_distance(place(make_core(), *pose))  # 1.70 m, a float32 value
    at = place(make_core(**{"termination.min_wall_distance": d}), *pose)
    assert leader_wall_distance(at) == d and reason(at) == "leader_wall"
    below = float(np.nextafter(np.float32(d), np.float32(0.0)))
    assert reason(place(make_core(**{"termination.min_wall_distance": below}), *pose)) != "leader_wall"


def test_follower_wall() -> None:
    # The follower heads 60 deg at the starboard wall, so |a_F| >= pi/3 fires too: the wall rule comes first.
    out = place(make_core(), (40.0, 0.0, 0.0), (22.0, -12.0, -math.pi / 3))
    gap = 15 - 12 - 1.5 * math.sin(math.pi / 3)  # 1.70 m, straight ahead of the +30 deg beam
    assert min(out.follower_obs[0, 0, 2:].tolist()) == pytest.approx(gap, abs=1e-4)
    assert reason(out) == "follower_wall"
    assert out.terminated.item() and not out.success.item()


def test_too_close() -> None:
    out = place(make_core(), (30.0, 0.0, 0.0), (28.0, 0.0, 0.0))
    assert out.follower_obs[0, 0, 0].item() == pytest.approx(2.0)
    assert reason(out) == "too_close"


def test_too_far() -> None:
    out = place(make_core(), (50.0, 0.0, 0.0), (16.9, 0.0, 0.0))
    assert out.follower_obs[0, 0, 0].item() == pytest.approx(33.1, abs=1e-5)
    assert reason(out) == "too_far"


def test_limits_are_inclusive_as_in_the_paper() -> None:
    # g_F = 33 and g_F = 3 are still allowed (|g_F| < 3 or > 33 terminate).
    assert reason(place(make_core(), (50.0, 0.0, 0.0), (17.0, 0.0, 0.0))) == "running"
    assert reason(place(make_core(), (30.0, 0.0, 0.0), (27.0, 0.0, 0.0))) == "running"


def test_heading_deviation() -> None:
    # a_F = 1.2 rad >= pi/3 while both AUVs stay 15 m or more from the walls.
    out = place(make_core(), (40.0, 0.0, 1.2), (20.0, 0.0, 1.2))
    assert out.follower_obs[0, 0, 1].item() == pytest.approx(1.2, abs=1e-6)
    assert min(out.follower_obs[0, 0, 2:].tolist()) > 2 and min(out.leader_obs[0, 0].tolist()) > 2
    assert reason(out) == "heading_deviation"
    out = place(make_core(), (40.0, 0.0, 1.0), (20.0, 0.0, 1.0))  # 1.0 < pi/3 = 1.047
    assert reason(out) == "running"


def test_collision_sideways_where_the_sonar_does_not_look() -> None:
    # A sonar looking only +/-10 deg ahead sees the port wall 0.7 m abeam at 0.7 / sin(10 deg) = 4.0 m > 2:
    # only the hull check (1 m in any direction) catches it.
    core = make_core(sonar={"fov": [-10.0, 10.0]})
    out = place(core, (30.0, 14.3, 0.0), (13.0, 0.0, 0.0))
    assert min(out.leader_obs[0, 0].tolist()) > 2
    assert reason(out) == "collision"
    assert out.terminated.item() and not out.success.item()


def test_collision_takes_precedence_over_the_sonar_rules() -> None:
    out = place(make_core(), (30.0, 14.3, 0.0), (13.0, 0.0, 0.0))
    assert min(out.leader_obs[0, 0].tolist()) == pytest.approx(0.7 / math.sin(math.pi / 3), abs=1e-4)  # 0.81
    assert reason(out) == "collision"


def test_collision_with_an_obstacle_corner() -> None:
    # task2's first obstacle spans x 55..60, y 25..45; the leader, heading -x, brushes its corner (60, 25).
    core = make_core(task="task2", sonar={"fov": [-10.0, 10.0]})
    out = place(core, (62.0, 24.5, math.pi), (79.0, 24.5, math.pi))  # to (60.5, 24.5), 0.71 m from it
    assert min(out.leader_obs[0, 0].tolist()) > 2  # the sonar looks past it: only the hull check fires
    assert reason(out) == "collision"
    assert reason(place(core, (63.0, 24.5, math.pi), (80.0, 24.5, math.pi))) == "running"  # 1.58 m away


def test_success_when_the_leader_passes_the_goal() -> None:
    out = place(make_core(), (239.0, 0.0, 0.0), (222.0, 0.0, 0.0))
    assert reason(out) == "success"
    assert out.terminated.item() and out.success.item() and not out.truncated.item()
    assert reason(place(make_core(), (238.0, 0.0, 0.0), (221.0, 0.0, 0.0))) == "running"  # 239.5 < 240


def test_a_failure_on_the_goal_step_is_no_success() -> None:
    out = place(make_core(), (239.0, 0.0, 0.0), (237.0, 0.0, 0.0))  # too close at the same time
    assert reason(out) == "too_close"
    assert out.terminated.item() and not out.success.item()


def test_truncated_at_max_steps() -> None:
    core = make_core(max_steps=3)
    outs = [core.step(torch.full((1, 2), GO_STRAIGHT)) for _ in range(3)]
    assert [reason(o) for o in outs] == ["running", "running", "truncated"]
    last = outs[-1]
    assert last.truncated.item() and not last.terminated.item() and not last.success.item()


def test_end_reasons_per_env_in_one_batch() -> None:
    core = make_core(num_envs=3)
    poses = torch.tensor(
        [[[40.0, 0.0], [20.0, 0.0]], [[30.0, 0.0], [28.0, 0.0]], [[239.0, 0.0], [222.0, 0.0]]]
    )
    core.position, core.heading, core.yaw_rate = poses, torch.zeros(3, 2), torch.zeros(3, 2)
    out = core.step(torch.full((3, 2), GO_STRAIGHT))
    assert [reason(out, b) for b in range(3)] == ["running", "too_close", "success"]
    assert out.terminated.tolist() == [False, True, True]
    assert out.success.tolist() == [False, False, True]
    assert out.truncated.tolist() == [False, False, False]


def test_a_big_batch_steps_each_env_as_a_single_one_would() -> None:
    # 300 envs x 2 AUVs x 11 segments take the caster's pruned path; one env its dense path.
    big, one = make_core(num_envs=300), make_core()
    gen = torch.Generator().manual_seed(0)
    for _ in range(30):
        action = torch.randint(5, (300, 2), generator=gen)
        out = big.step(action)
        big.reset(out.done)
    for b in (0, 123, 299):
        one.position, one.heading = big.position[b : b + 1].clone(), big.heading[b : b + 1].clone()
        one.yaw_rate, one.steps = big.yaw_rate[b : b + 1].clone(), big.steps[b : b + 1].clone()
        action = torch.randint(5, (300, 2), generator=gen)
        single, batched = one.step(action[b : b + 1]), big.step(action)
        assert torch.allclose(single.leader_obs[0], batched.leader_obs[b], atol=1e-4)
        assert torch.allclose(single.follower_obs[0], batched.follower_obs[b], atol=1e-4)
        assert single.end_reason[0] == batched.end_reason[b]


# --- rewards ------------------------------------------------------------------------------------------
def paper_rewards(d_l: float, d_f: float, g: float, a: float) -> tuple[float, float]:
    """r_L and r_F of the paper's Evaluation Metrics, written out."""
    r_l = 1 - abs(d_l - 17.3) / 8.65
    r_c = -abs(a) * 3 / math.pi + abs(1 - abs(g - 18) / 15)
    r_a = 1 - abs(d_f - 17.3) / 8.65
    return r_l, 0.5 * r_c + 0.5 * r_a


def test_rewards_at_the_start() -> None:
    core = make_core()
    r_l, r_f = paper_rewards(SAFE, SAFE, 17.0, 0.0)
    assert (r_l, r_f) == pytest.approx((0.997629, 0.965481), abs=1e-6)
    assert core.eval_rewards()[0].tolist() == pytest.approx([r_l, r_f], abs=1e-5)
    out = core.step(torch.full((1, 2), GO_STRAIGHT))  # the pipe is still straight 1.5 m on
    assert out.eval_reward.shape == (1, 2)
    assert out.eval_reward[0].tolist() == pytest.approx([r_l, r_f], abs=1e-5)


def test_rewards_with_deviation_and_an_off_centre_follower() -> None:
    # Follower at (10, 0) heading 0.3 moves to (11.433, 0.443); the leader (40, 0) heading 0 to (41.5, 0).
    fx, fy = moved(10.0, 0.0, 0.3)
    g = math.hypot(41.5 - fx, fy)  # 30.070
    a = 0.3 - math.atan2(-fy, 41.5 - fx)  # 0.31474
    d_f = (15 - fy) / math.sin(0.3 + math.pi / 3)  # the +60 deg edge beam meets the port wall first: 14.93
    out = place(make_core(), (40.0, 0.0, 0.0), (10.0, 0.0, 0.3))
    assert out.follower_obs[0, 0, :2].tolist() == pytest.approx([g, a], abs=1e-5)
    assert min(out.follower_obs[0, 0, 2:].tolist()) == pytest.approx(d_f, abs=1e-4)
    assert out.eval_reward[0].tolist() == pytest.approx(paper_rewards(SAFE, d_f, g, a), abs=1e-5)


def test_follower_reward_takes_the_absolute_value_beyond_33_m() -> None:
    out = place(make_core(), (40.0, 0.0, 0.0), (4.0, 0.0, 0.0))  # g = 36: |1 - 18/15| = 0.2, not -0.2
    r_l, r_f = paper_rewards(SAFE, SAFE, 36.0, 0.0)
    assert r_f == pytest.approx(0.5 * 0.2 + 0.5 * r_l)
    assert out.eval_reward[0].tolist() == pytest.approx([r_l, r_f], abs=1e-5)


# --- reset ------------------------------------------------------------------------------------------
def test_partial_reset_only_touches_masked_envs() -> None:
    core = make_core(num_envs=3)
    for k in range(6):
        core.step(torch.tensor([[0, 1], [3, 4], [k % 5, 2]]))
    before = {name: getattr(core, name).clone() for name in ("position", "heading", "yaw_rate", "steps")}
    obs_before = (core.leader_obs.clone(), core.follower_obs.clone())
    core.reset(torch.tensor([True, False, True]))
    fresh = make_core()
    for b in (0, 2):
        assert torch.equal(core.position[b], fresh.position[0])
        assert torch.equal(core.heading[b], fresh.heading[0])
        assert core.yaw_rate[b].abs().sum() == 0 and core.steps[b] == 0
        assert torch.allclose(core.leader_obs[b], fresh.leader_obs[0], atol=1e-5)
        assert torch.allclose(core.follower_obs[b], fresh.follower_obs[0], atol=1e-5)
    for name, value in before.items():
        assert torch.equal(getattr(core, name)[1], value[1]), name  # bit for bit
    assert torch.equal(core.leader_obs[1], obs_before[0][1])
    assert torch.equal(core.follower_obs[1], obs_before[1][1])


def test_reset_does_not_overwrite_tensors_handed_out_before() -> None:
    core = make_core(num_envs=2)
    out = place(core, (30.0, 0.0, 0.0), (28.0, 0.0, 0.0))  # too close in both envs
    position, leader_obs, follower_obs = core.position, out.leader_obs, out.follower_obs
    kept = position.clone(), leader_obs.clone(), follower_obs.clone()
    core.reset(torch.tensor([True, False]))
    core.reset()
    assert torch.equal(position, kept[0])
    assert torch.equal(leader_obs, kept[1]) and torch.equal(follower_obs, kept[2])


def test_empty_mask_is_a_no_op() -> None:
    core = make_core(num_envs=2)
    core.step(torch.full((2, 2), 0))
    position = core.position.clone()
    core.reset(torch.tensor([False, False]))
    assert torch.equal(core.position, position)


# --- perturbed starts ------------------------------------------------------------------------------
PERTURBED = {"lateral": 4.0, "heading_deg": 10.0}


def start_of(core: FormationCore) -> tuple[torch.Tensor, torch.Tensor]:
    return core.position.clone(), core.heading.clone()


def test_perturbed_starts_are_seeded_per_auv_within_the_range() -> None:
    """Task I starts on the x axis: a lateral offset moves an AUV in y only, its own draw per AUV."""
    core = make_core(num_envs=128, start=PERTURBED)
    core.seed(3)
    core.reset()
    pos, head = start_of(core)
    assert torch.equal(pos[..., 0], torch.tensor([18.0, 1.0]).expand(128, -1))
    y, deg = pos[..., 1], torch.rad2deg(head)
    assert y.abs().max() <= 4.0 and y.abs().max() > 3.5
    assert deg.abs().max() <= 10.0 + 1e-4 and deg.abs().max() > 9.0
    assert not torch.equal(y[:, 0], y[:, 1]) and not torch.equal(deg[:, 0], deg[:, 1])
    # the observation is the one of the new poses: g_F and a_F recomputed, not the paper start's
    rel = pos[:, 0] - pos[:, 1]
    assert torch.allclose(core.follower_obs[:, 0, 0], rel.norm(dim=-1), atol=1e-5)
    expected_a = wrap_angle(head[:, 1] - torch.atan2(rel[:, 1], rel[:, 0]))
    assert torch.allclose(core.follower_obs[:, 0, 1], expected_a, atol=1e-5)
    again = make_core(num_envs=128, start=PERTURBED)
    again.seed(3)
    again.reset()
    assert all(torch.equal(a, b) for a, b in zip(start_of(again), (pos, head), strict=True))
    other = make_core(num_envs=128, start=PERTURBED)
    other.seed(4)
    other.reset()
    assert not torch.equal(other.position, pos)
    core.reset()  # every reset draws new starts
    assert not torch.equal(core.position, pos)


def test_perturbed_starts_do_not_depend_on_the_disturbances_and_split_by_seed_chunk() -> None:
    noisy = make_core(num_envs=8, start=PERTURBED, disturbance={"sonar_noise_std": 0.5})
    noisy.seed([5, 9])
    noisy.reset()
    for k, seed in enumerate((5, 9)):
        solo = make_core(num_envs=4, start=PERTURBED)
        solo.seed(seed)
        solo.reset()
        assert torch.equal(noisy.position[4 * k : 4 * k + 4], solo.position)
        assert torch.equal(noisy.heading[4 * k : 4 * k + 4], solo.heading)


def test_a_partial_reset_draws_new_starts_for_the_masked_envs_only() -> None:
    core = make_core(num_envs=3, start=PERTURBED)
    for _ in range(4):
        core.step(torch.full((3, 2), GO_STRAIGHT))
    before = start_of(core)
    core.reset(torch.tensor([False, True, False]))
    after = start_of(core)
    for b in (0, 2):
        assert torch.equal(after[0][b], before[0][b]) and torch.equal(after[1][b], before[1][b])
    assert torch.equal(after[0][1, :, 0], torch.tensor([18.0, 1.0])) and after[0][1, :, 1].abs().max() <= 4
    assert core.steps.tolist() == [4, 0, 4]


def test_a_zero_range_is_the_papers_start_bit_for_bit() -> None:
    zero, paper = make_core(num_envs=2, start={"lateral": 0.0, "heading_deg": 0.0}), make_core(num_envs=2)
    for k in range(5):
        a, b = zero.step(torch.full((2, 2), k % 5)), paper.step(torch.full((2, 2), k % 5))
    assert torch.equal(a.follower_obs, b.follower_obs) and torch.equal(zero.position, paper.position)
    zero.reset()
    paper.reset()
    assert torch.equal(zero.position, paper.position) and torch.equal(zero.follower_obs, paper.follower_obs)


# --- more followers -------------------------------------------------------------------------------
def test_two_followers_spawn_17_m_apart_and_form_a_chain() -> None:
    core = make_core(num_followers=2)
    assert core.n_agents == 3
    assert core.position[0].tolist() == [[18.0, 0.0], [1.0, 0.0], [-16.0, 0.0]]
    assert core.leader_obs.shape == (1, 1, 6) and core.follower_obs.shape == (1, 2, 8)
    assert core.follower_obs[0, :, 0].tolist() == pytest.approx([17.0, 17.0])
    # Follower_1 tracks follower_0, not the leader: with follower_0 5 m to port, g and a follow it.
    out = place(core, (40.0, 0.0, 0.0), (20.0, 5.0, 0.0), (5.0, 0.0, 0.0))
    g, a = out.follower_obs[0, :, 0].tolist(), out.follower_obs[0, :, 1].tolist()
    assert g == pytest.approx([math.hypot(20, 5), math.hypot(15, 5)], abs=1e-5)
    assert a == pytest.approx([math.atan2(5, 20), -math.atan2(5, 15)], abs=1e-6)
    assert out.eval_reward.shape == (1, 3)


def test_follower_spawn_follows_the_centerline_around_a_bend() -> None:
    # task3 starts straight: follower_1 at s = 61 - 17 = 44 along the centerline from (-60, 0): (-16, 0).
    core = make_core(task="task3", num_followers=3)
    assert core.position[0, 2:].tolist() == [[-16.0, 0.0], [-33.0, 0.0]]


def test_too_many_followers_do_not_fit_behind_the_start() -> None:
    with pytest.raises(TaskError, match="num_followers=5 does not fit: follower_4"):
        make_core(num_followers=5)


def test_num_envs_must_be_positive() -> None:
    with pytest.raises(ValueError, match="num_envs"):
        make_core(num_envs=0)


# --- disturbances --------------------------------------------------------------------------------
def test_current_drifts_and_sonar_noise_is_seeded() -> None:
    core = make_core(disturbance={"current_velocity": [0.0, 0.3]})
    core.step(torch.full((1, 2), GO_STRAIGHT))
    assert core.position[0].flatten().tolist() == pytest.approx([19.5, 0.3, 2.5, 0.3], abs=1e-6)
    noisy = [make_core(disturbance={"sonar_noise_std": 0.5}) for _ in range(3)]
    noisy[0].seed(7)
    noisy[1].seed(7)
    noisy[2].seed(8)
    obs = [c.step(torch.full((1, 2), GO_STRAIGHT)).leader_obs for c in noisy]
    assert torch.equal(obs[0], obs[1]) and not torch.equal(obs[0], obs[2])
    assert (obs[0] >= 0).all() and (obs[0] <= 33).all()


def test_task2_is_task1_until_the_leader_has_turned_the_first_bend() -> None:
    # The paper's AUVs first meet Task II's obstacles after the first turn: the optimal expert (no
    # exploration, no noise) senses exactly what it senses in Task I until then, and the same poses follow.
    runs = {}
    for task in ("task1", "task2"):
        core = make_core(task=task)
        expert = PipeExpert(core, load_expert_config("optimal"))
        sonar, arc = [], []
        for _ in range(80):
            sonar.append(core.sonar_readings[0])
            arc.append(core.arc_length(core.position[0, :1]).item())
            assert not core.step(expert.act()).done.any()
        runs[task] = torch.stack(sonar), arc
    (sonar1, arc1), (sonar2, _) = runs["task1"], runs["task2"]
    same = (sonar1 == sonar2).all(dim=-1)  # [steps, agents]
    first = [int((~same[:, agent]).nonzero()[0]) for agent in (0, 1)]  # first step each agent sees one
    assert arc1[first[0]] > load_task("task2").centerline_lengths[1]  # 130 m: the first bend
    assert first[1] > first[0]  # the follower, 17 m behind, later
