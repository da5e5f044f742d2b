"""Typed schema of the world's constants; the values themselves live only in ``conf/env/default.yaml``.

The schema is what Hydra validates overrides against and what :func:`env_config` builds from the YAML
plus keyword overrides, so a typo or a bad value fails before any tensor is made.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from omegaconf import MISSING, OmegaConf
from omegaconf.errors import ConfigKeyError

from magaisil.checks import schema_key_error
from magaisil.envs.geometry import CONF_DIR
from magaisil.envs.sonar import CASTERS


def _check(ok: bool, name: str, allowed: str, value: Any) -> None:
    if not ok:
        raise ValueError(f"env.{name} must be {allowed}, got {value!r}")


def _omegaconf_error(err: Exception, what: str) -> ValueError:
    """omegaconf's error as one line naming the env field: an unknown key with its close matches (as every
    schema's, :func:`magaisil.checks.schema_key_error`), anything else with omegaconf's first line only
    (the rest repeats ``full_key`` and ``object_type`` on lines of their own)."""
    unknown = schema_key_error(err, "env.") if isinstance(err, ConfigKeyError) else None
    if unknown is not None:
        return unknown
    full_key = getattr(err, "full_key", None)
    first = str(err).splitlines()[0] if str(err) else type(err).__name__
    return ValueError(f"{what} env.{full_key}: {first}" if full_key else f"{what}: {first}")


@dataclass
class ManoeuvringConfig:
    """REMUS 100 coefficients of :mod:`magaisil.envs.manoeuvring` (values and sources in the YAML)."""

    mass: float = MISSING
    iz: float = MISSING
    x_udot: float = MISSING
    y_vdot: float = MISSING
    y_rdot: float = MISSING
    n_vdot: float = MISSING
    n_rdot: float = MISSING
    x_uu: float = MISSING
    y_vv: float = MISSING
    y_rr: float = MISSING
    y_uv: float = MISSING
    y_ur: float = MISSING
    n_vv: float = MISSING
    n_rr: float = MISSING
    n_uv: float = MISSING
    n_ur: float = MISSING
    y_uudr: float = MISSING
    n_uudr: float = MISSING
    propeller_thrust: float = MISSING
    max_rudder_deg: float = MISSING
    rudder_time_constant: float = MISSING
    max_rudder_rate_deg: float = MISSING
    substeps: int = MISSING

    def validate(self) -> None:
        at = "dynamics.manoeuvring"
        for name in ("mass", "iz", "propeller_thrust", "max_rudder_deg", "rudder_time_constant"):
            _check(getattr(self, name) > 0, f"{at}.{name}", "> 0", getattr(self, name))
        _check(
            self.max_rudder_rate_deg > 0, f"{at}.max_rudder_rate_deg", "> 0 deg/s", self.max_rudder_rate_deg
        )
        _check(self.x_uu < 0, f"{at}.x_uu", "< 0 (drag)", self.x_uu)
        _check(self.mass - self.y_vdot > 0, f"{at}.y_vdot", f"< mass ({self.mass})", self.y_vdot)
        _check(self.iz - self.n_rdot > 0, f"{at}.n_rdot", f"< iz ({self.iz})", self.n_rdot)
        _check(self.substeps >= 1, f"{at}.substeps", ">= 1", self.substeps)


@dataclass
class DynamicsConfig:
    model: str = MISSING
    surge_speed: float = MISSING
    nomoto_gain: float = MISSING
    nomoto_time: float = MISSING
    hull_radius: float = MISSING
    manoeuvring: ManoeuvringConfig = field(default_factory=ManoeuvringConfig)

    def validate(self) -> None:
        from magaisil.envs.dynamics import DYNAMICS

        _check(self.model in DYNAMICS, "dynamics.model", f"one of {sorted(DYNAMICS)}", self.model)
        for name in ("surge_speed", "nomoto_gain", "nomoto_time", "hull_radius"):
            _check(getattr(self, name) > 0, f"dynamics.{name}", "> 0", getattr(self, name))
        self.manoeuvring.validate()


@dataclass
class ActionsConfig:
    names: list[str] = MISSING
    upper_rudder_deg: list[float] = MISSING

    def validate(self) -> None:
        _check(
            len(self.names) == len(self.upper_rudder_deg) > 0,
            "actions",
            "two lists of equal, non-zero length (names, upper_rudder_deg)",
            (self.names, self.upper_rudder_deg),
        )


@dataclass
class SonarConfig:
    fov: list[float] = MISSING
    sectors: int = MISSING
    beams: int = MISSING
    max_range: float = MISSING
    caster: str = MISSING

    def validate(self) -> None:
        _check(self.caster in CASTERS, "sonar.caster", f"one of {sorted(CASTERS)}", self.caster)
        _check(
            len(self.fov) == 2 and self.fov[0] < self.fov[1], "sonar.fov", "[low, high] in degrees", self.fov
        )
        _check(
            self.sectors > 0 and self.beams % self.sectors == 0,
            "sonar.beams",
            f"a positive multiple of sonar.sectors ({self.sectors})",
            self.beams,
        )


@dataclass
class TerminationConfig:
    min_wall_distance: float = MISSING
    min_leader_distance: float = MISSING
    max_leader_distance: float = MISSING
    max_heading_deviation_deg: float = MISSING


@dataclass
class RewardConfig:
    safe_distance: float = MISSING
    wall_scale: float = MISSING
    follow_distance: float = MISSING
    follow_scale: float = MISSING
    follower_track_weight: float = MISSING


@dataclass
class DisturbanceConfig:
    current_velocity: list[float] = MISSING
    current_noise_std: float = MISSING
    sonar_noise_std: float = MISSING

    def validate(self) -> None:
        _check(
            len(self.current_velocity) == 2, "disturbance.current_velocity", "[vx, vy]", self.current_velocity
        )
        _check(self.current_noise_std >= 0, "disturbance.current_noise_std", ">= 0", self.current_noise_std)
        _check(self.sonar_noise_std >= 0, "disturbance.sonar_noise_std", ">= 0", self.sonar_noise_std)


@dataclass
class StartConfig:
    """Seeded offsets of each AUV's start from the task's, drawn at every reset (zero: the paper's start)."""

    lateral: float = MISSING  # m, uniform in [-lateral, lateral] across the centerline
    heading_deg: float = MISSING  # deg, uniform in [-heading_deg, heading_deg]

    def validate(self) -> None:
        _check(self.lateral >= 0, "start.lateral", ">= 0 m", self.lateral)
        _check(0 <= self.heading_deg < 90, "start.heading_deg", "in [0, 90) deg", self.heading_deg)

    @property
    def perturbed(self) -> bool:
        return self.lateral > 0 or self.heading_deg > 0


@dataclass
class EnvConfig:
    dt: float = MISSING
    substeps: int = MISSING
    max_steps: int = MISSING
    num_followers: int = MISSING
    follower_spacing: float = MISSING
    dynamics: DynamicsConfig = field(default_factory=DynamicsConfig)
    actions: ActionsConfig = field(default_factory=ActionsConfig)
    sonar: SonarConfig = field(default_factory=SonarConfig)
    termination: TerminationConfig = field(default_factory=TerminationConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    start: StartConfig = field(default_factory=StartConfig)

    def validate(self) -> None:
        _check(self.dt > 0, "dt", "> 0 s", self.dt)
        _check(self.substeps >= 1, "substeps", ">= 1", self.substeps)
        _check(self.max_steps >= 1, "max_steps", ">= 1", self.max_steps)
        _check(self.num_followers >= 1, "num_followers", ">= 1", self.num_followers)
        _check(self.follower_spacing > 0, "follower_spacing", "> 0 m", self.follower_spacing)
        for f in fields(self):  # the sections first: the step-size rule below reads their values
            child = getattr(self, f.name)
            if hasattr(child, "validate"):
                child.validate()
        dist = self.disturbance
        drift = math.hypot(*dist.current_velocity) + 3 * dist.current_noise_std
        move = self.dt * (self.dynamics.surge_speed + drift)
        two_radii = 2 * self.dynamics.hull_radius
        _check(
            move < two_radii,
            "dt",
            f"small enough that one step moves less than 2 hull radii ({two_radii} m), "
            "so no AUV can pass through a wall between two steps; it moves",
            f"{move:.2f} m",
        )

    @property
    def max_heading_deviation(self) -> float:
        return math.radians(self.termination.max_heading_deviation_deg)


def env_config(overrides: dict[str, Any] | None = None) -> EnvConfig:
    """``conf/env/default.yaml`` merged with ``overrides`` (nested dicts or dotted keys), validated."""
    base = OmegaConf.merge(OmegaConf.structured(EnvConfig), OmegaConf.load(CONF_DIR / "env" / "default.yaml"))
    if overrides and isinstance(overrides.get("dynamics"), str):  # make_env(..., dynamics="manoeuvring")
        overrides = {**overrides, "dynamics": {"model": overrides["dynamics"]}}
    if overrides:
        dotted = [f"{k}={v}" for k, v in overrides.items() if "." in k]
        nested = {k: v for k, v in overrides.items() if "." not in k}
        try:
            base = OmegaConf.merge(base, nested, OmegaConf.from_dotlist(dotted))
        except Exception as err:  # omegaconf raises several types; all mean "bad override"
            raise _omegaconf_error(err, "invalid env override") from err
    try:
        cfg: EnvConfig = OmegaConf.to_object(base)  # type: ignore[assignment]
    except Exception as err:
        raise _omegaconf_error(err, "invalid env config") from err
    cfg.validate()
    return cfg
