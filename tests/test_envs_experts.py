"""magaisil.envs.experts: the experts' configs, the swing of the pursuit point in numbers (none, constant,
decaying after each bend) and the rudder action chosen for a known heading error. What the experts'
demonstrations measure is pinned in tests/test_data_record.py."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch

from magaisil.envs.config import env_config
from magaisil.envs.core import FormationCore
from magaisil.envs.experts import ExpertConfig, PipeExpert, SwingConfig, load_expert_config
from magaisil.envs.geometry import load_task

GO_STRAIGHT = 2


def core(num_envs: int = 1) -> FormationCore:
    return FormationCore(load_task("task1"), env_config(None), num_envs)


def test_the_shipped_experts_and_a_yaml_path_load_against_the_schema(tmp_path: Path) -> None:
    optimal = load_expert_config("optimal")
    assert (optimal.lookahead, optimal.gain, optimal.leader_swing, optimal.follower_swing) == (
        12.0,
        0.6,
        None,
        None,
    )
    sub = load_expert_config("suboptimal")
    assert sub.leader_swing == SwingConfig(amplitude=6.0, wavelength=60.0, decay=60.0)
    assert sub.follower_swing == SwingConfig(amplitude=3.0, wavelength=90.0, decay=None)
    mine = tmp_path / "mine.yaml"
    mine.write_text("name: mine\ngain: 0.9\n")
    assert load_expert_config(str(mine)) == ExpertConfig(name="mine", gain=0.9)
    with pytest.raises(ValueError, match=r"unknown expert 'nope': use one of \[.*'optimal'.*\]"):
        load_expert_config("nope")


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("lookahead", 0.0, "expert.lookahead and expert.gain must be > 0, got 0.0, 0.6"),
        ("gain", -1.0, "expert.lookahead and expert.gain must be > 0, got 12.0, -1.0"),
        ("exploration_epsilon", 1.5, r"expert.exploration_epsilon must be in \[0, 1\], got 1.5"),
    ],
)
def test_a_bad_expert_config_fails_naming_the_field(field: str, value: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PipeExpert(core(), ExpertConfig(**{field: value}))


def test_the_pursuit_points_swing_in_numbers() -> None:
    """Leader: amplitude 2 m, 40 m period, decaying over 10 m after each bend (nothing before the first);
    follower: a constant 1 m, 80 m period weave from the start of the centerline."""
    cfg = ExpertConfig(
        leader_swing=SwingConfig(amplitude=2.0, wavelength=40.0, decay=10.0),
        follower_swing=SwingConfig(amplitude=1.0, wavelength=80.0),
    )
    expert = PipeExpert(core(), cfg)
    bend = float(expert.vertices[0])  # 130 m along Task I's centerline
    assert bend == 130.0
    s = torch.tensor([[bend - 5.0, 20.0]])  # the leader before the first bend, the follower anywhere
    torch.testing.assert_close(expert._offset(s), torch.tensor([[0.0, math.sin(2 * math.pi / 80 * 20.0)]]))
    s = torch.tensor([[bend + 5.0, 20.0]])  # 5 m past the bend: 2 exp(-0.5) sin(pi / 4) = 0.8578
    want = 2.0 * math.exp(-0.5) * math.sin(math.pi / 4)
    assert expert._offset(s)[0, 0].item() == pytest.approx(want, rel=1e-6)
    assert want == pytest.approx(0.8578, abs=1e-4)
    expert.phase = torch.full_like(expert.phase, math.pi / 2)  # a drawn phase shifts the sine
    assert expert._offset(s)[0, 0].item() == pytest.approx(
        2.0 * math.exp(-0.5) * math.cos(math.pi / 4), rel=1e-6
    )
    no_swing = PipeExpert(core(), ExpertConfig())
    assert torch.equal(no_swing._offset(s), torch.zeros(1, 2))


def test_reset_draws_new_phases_only_where_asked() -> None:
    expert = PipeExpert(core(num_envs=3), load_expert_config("suboptimal"))
    expert.reset(generator=torch.Generator().manual_seed(0))
    first = expert.phase.clone()
    assert first.shape == (3, 2) and ((0 <= first) & (first < 2 * math.pi)).all()
    expert.reset(torch.tensor([False, True, False]), generator=torch.Generator().manual_seed(1))
    assert torch.equal(expert.phase[[0, 2]], first[[0, 2]]) and not torch.equal(expert.phase[1], first[1])


def test_the_rudder_action_closest_to_the_desired_yaw_rate() -> None:
    """On the centerline heading along it: straight ahead. Turned 0.3 rad off it, the desired yaw rate is
    0.6 * 0.3 = 0.18 rad/s towards the line, and the expert takes the hardest rudder that way."""
    c = core()
    expert = PipeExpert(c, ExpertConfig())
    assert expert.act().tolist() == [[GO_STRAIGHT, GO_STRAIGHT]]
    rates = expert.yaw_rates.tolist()
    c.heading = torch.tensor([[0.3, -0.3]])  # leader turned left of the line, follower right of it
    actions = expert.act()[0].tolist()
    assert rates[actions[0]] == min(rates) and rates[actions[1]] == max(rates)
