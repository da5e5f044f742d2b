"""magaisil.envs.config: the world's constants from conf/env/default.yaml, overridden as nested or dotted
keys, each bad value failing in one line naming its env field (the step-size rule included)."""

from __future__ import annotations

import math

import pytest

from magaisil.envs.config import env_config


def test_the_defaults_come_from_the_yaml() -> None:
    cfg = env_config()
    assert (cfg.dt, cfg.substeps, cfg.max_steps, cfg.num_followers, cfg.follower_spacing) == (
        1.0,
        2,
        600,
        1,
        17.0,
    )
    assert (cfg.dynamics.model, cfg.dynamics.surge_speed, cfg.dynamics.hull_radius) == ("nomoto", 1.5, 1.0)
    assert cfg.max_heading_deviation == pytest.approx(math.radians(cfg.termination.max_heading_deviation_deg))


def test_overrides_nested_dotted_and_the_dynamics_shorthand() -> None:
    assert env_config().sonar.caster == "sector"
    cfg = env_config({"max_steps": 300, "dynamics.surge_speed": 1.2, "sonar": {"caster": "beams"}})
    assert (cfg.max_steps, cfg.dynamics.surge_speed, cfg.sonar.caster) == (300, 1.2, "beams")
    assert cfg.dynamics.hull_radius == 1.0  # the rest of a section a dotted key touches is kept
    assert env_config({"dynamics": "manoeuvring"}).dynamics.model == "manoeuvring"


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"max_steps": 0}, r"^env.max_steps must be >= 1, got 0$"),
        ({"dynamics.model": "nomotto"}, r"^env.dynamics.model must be one of \['manoeuvring', 'nomoto'\]"),
        ({"disturbance.sonar_noise_std": -0.1}, r"^env.disturbance.sonar_noise_std must be >= 0, got -0.1$"),
        ({"start.lateral": -1.0}, r"^env.start.lateral must be >= 0 m, got -1.0$"),
        ({"start": {"heading_deg": 90.0}}, r"^env.start.heading_deg must be in \[0, 90\) deg, got 90.0$"),
        # 2 s at 1.5 m/s: 3 m a step, more than the 2 m of two hull radii
        (
            {"dt": 2.0},
            r"^env.dt must be small enough that one step moves less than 2 hull radii \(2.0 m\).*'3.00 m'$",
        ),
        # an unknown key, nested or dotted, at any depth: one line with the close matches
        ({"dtt": 1.0}, r"^unknown key env.dtt \(close matches: dt\)$"),
        ({"sonar": {"beamz": 3}}, r"^unknown key env.sonar.beamz \(close matches: beams\)$"),
        (
            {"dynamics.manoeuvring.mas": 3},
            r"^unknown key env.dynamics.manoeuvring.mas \(close matches: mass\)$",
        ),
        (
            {"surge_speed": 1.2},
            r"^unknown key env.surge_speed \(env has actions, disturbance, dt, dynamics, ",
        ),
        # a value of the wrong type: omegaconf's first line, after the field
        (
            {"sonar.beams": "x"},
            r"^invalid env override env.sonar.beams: Value 'x' of type 'str' could not be ",
        ),
    ],
)
def test_a_bad_value_fails_naming_its_field(overrides: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message) as err:
        env_config(overrides)
    assert "\n" not in str(err.value)
