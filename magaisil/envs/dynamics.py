"""AUV kinematics: constant surge speed and first-order Nomoto yaw, batched over any leading shape.

The paper's Gazebo model is replaced by the classic steering model ``T dr/dt + r = K delta``: with a
constant rudder angle the yaw rate relaxes exponentially to ``K delta`` and the AUV settles on a circle of
radius ``U / (K delta)``. Within a sub-step the yaw-rate ODE is solved exactly, and the position moves
along the chord of the arc the heading sweeps, so the steady turning radius is exact.
"""

from __future__ import annotations

import math

import torch

from magaisil.envs.config import EnvConfig


class NomotoDynamics:
    """Maps actions to rudder angles and integrates (position, heading, yaw rate) over one env step."""

    def __init__(self, cfg: EnvConfig, device: torch.device | str = "cpu") -> None:
        d = cfg.dynamics
        self.speed, self.gain, self.time_constant = d.surge_speed, d.nomoto_gain, d.nomoto_time
        self.h = cfg.dt / cfg.substeps
        self.substeps = cfg.substeps
        self.decay = math.exp(-self.h / self.time_constant)
        # Upper rudder to starboard (positive) turns the AUV right, i.e. a negative (clockwise) yaw rate.
        self.rudder = -torch.tensor([math.radians(a) for a in cfg.actions.upper_rudder_deg], device=device)

    @property
    def n_actions(self) -> int:
        return int(self.rudder.shape[0])

    def step(
        self,
        position: torch.Tensor,
        heading: torch.Tensor,
        yaw_rate: torch.Tensor,
        action: torch.Tensor,
        current: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One env step. position [..., 2], heading/yaw_rate [...], action [...] int, current [..., 2] m/s."""
        r_ss = self.gain * self.rudder[action]
        for _ in range(self.substeps):
            turned = r_ss * self.h + (yaw_rate - r_ss) * self.time_constant * (1 - self.decay)
            yaw_rate = r_ss + (yaw_rate - r_ss) * self.decay
            chord = self.speed * self.h * torch.sinc(turned / (2 * math.pi))  # torch.sinc is sin(pi x)/(pi x)
            mid = heading + turned / 2
            position = position + chord[..., None] * torch.stack([torch.cos(mid), torch.sin(mid)], dim=-1)
            if current is not None:
                position = position + current * self.h
            heading = heading + turned
        heading = torch.remainder(heading + math.pi, 2 * math.pi) - math.pi
        return position, heading, yaw_rate
