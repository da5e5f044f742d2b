"""The forward-looking sonar: 600 beams over [-60, 60] deg in 6 sectors, 33 m range (paper Sec. State
Representation). Each sector reports the shortest beam distance, ``max_range`` when nothing is hit.

Two casters compute the same numbers:

* :func:`cast_beams`, the reference: every beam against every segment (exact ray-segment intersection).
  Cost B x agents x beams x segments.
* :func:`cast_sectors`, the fast one. A sector reading is a minimum over beams of a minimum over
  segments, and minima commute, so it is the minimum over segments of that segment's closest beam. Along
  a straight segment the hit distance along a ray at angle phi is ``p / cos(phi - phi_n)`` (p the distance
  to the segment's line, phi_n the direction of its foot), which grows with ``|phi - phi_n|``. So, per
  segment and sector, the closest beam is the beam nearest to phi_n inside the range of beams that hit the
  segment: O(1) work per (segment, sector) instead of O(beams), and the *same discrete beams* as the
  reference, so it matches it to float precision (a test checks 1 cm on random poses).

Beam k points at ``fov[0] + k * (fov[1] - fov[0]) / (beams - 1)``, so the outermost beams lie on the
detection range's edges: centred in a straight 30 m pipe they hit the walls at 15 / sin(60 deg) = 17.32 m,
the paper's "safe distance 17.3".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

_TWO_PI = 2 * math.pi


@dataclass(frozen=True)
class SonarSpec:
    fov: tuple[float, float]  # rad, in the AUV frame
    sectors: int
    beams: int
    max_range: float

    def __post_init__(self) -> None:
        if self.beams % self.sectors:
            raise ValueError(f"sonar.beams ({self.beams}) must be a multiple of sonar.sectors ({self.sectors})")
        if not (-math.pi < self.fov[0] < self.fov[1] < math.pi and self.fov[1] - self.fov[0] < math.pi):
            raise ValueError(f"sonar.fov must lie inside (-180, 180) deg and span less than 180 deg, got {self.fov}")
        if self.max_range <= 0:
            raise ValueError(f"sonar.max_range must be > 0, got {self.max_range}")

    @property
    def beam_step(self) -> float:
        return (self.fov[1] - self.fov[0]) / (self.beams - 1)

    def beam_angles(self, device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32) -> torch.Tensor:
        return self.fov[0] + torch.arange(self.beams, device=device, dtype=dtype) * self.beam_step


def _wrap(angle: torch.Tensor) -> torch.Tensor:
    """Wrap to [-pi, pi)."""
    return torch.remainder(angle + math.pi, _TWO_PI) - math.pi


def _to_local(position: torch.Tensor, heading: torch.Tensor, segments: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """Segment endpoints in each AUV's frame: x forward, y to port. Shapes [..., S]."""
    c, s = torch.cos(heading)[..., None], torch.sin(heading)[..., None]
    ax = segments[:, 0, 0] - position[..., 0:1]
    ay = segments[:, 0, 1] - position[..., 1:2]
    bx = segments[:, 1, 0] - position[..., 0:1]
    by = segments[:, 1, 1] - position[..., 1:2]
    return c * ax + s * ay, c * ay - s * ax, c * bx + s * by, c * by - s * bx


def cast_beams(position: torch.Tensor, heading: torch.Tensor, segments: torch.Tensor, spec: SonarSpec) -> torch.Tensor:
    """Reference caster. position [..., 2], heading [...], segments [S, 2, 2] -> readings [..., sectors]."""
    ax, ay, bx, by = (t[..., None, :] for t in _to_local(position, heading, segments))  # [..., 1, S]
    phi = spec.beam_angles(position.device, position.dtype)[:, None]  # [beams, 1]
    ux, uy = torch.cos(phi), torch.sin(phi)
    ex, ey = bx - ax, by - ay
    denom = ux * ey - uy * ex
    safe = torch.where(denom.abs() > 1e-12, denom, torch.ones_like(denom))
    t = (ax * ey - ay * ex) / safe  # distance along the beam
    u = (ax * uy - ay * ux) / safe  # position along the segment
    hit = (denom.abs() > 1e-12) & (t >= 0) & (u >= 0) & (u <= 1)
    dist = torch.where(hit, t, torch.full_like(t, math.inf)).amin(dim=-1).clamp(max=spec.max_range)
    return dist.unflatten(-1, (spec.sectors, spec.beams // spec.sectors)).amin(dim=-1)


def cast_sectors(
    position: torch.Tensor, heading: torch.Tensor, segments: torch.Tensor, spec: SonarSpec
) -> torch.Tensor:
    """Fast exact caster, same contract and same beams as :func:`cast_beams`.

    Only (AUV, segment) pairs whose closest point lies within range are processed: in a 30 m pipe that
    is a handful of the segments, so the per-sector work shrinks with the size of the world.
    """
    lead = position.shape[:-1]
    ax, ay, bx, by = (t.reshape(-1, segments.shape[0]) for t in _to_local(position, heading, segments))
    ex, ey = bx - ax, by - ay
    e2 = (ex * ex + ey * ey).clamp(min=1e-12)
    proj = (ax * ex + ay * ey) / e2
    t = (-proj).clamp(0.0, 1.0)
    near = (ax + t * ex) ** 2 + (ay + t * ey) ** 2 < spec.max_range**2
    auv, seg = near.nonzero(as_tuple=True)
    ax, ay, ex, ey, proj = ax[auv, seg], ay[auv, seg], ex[auv, seg], ey[auv, seg], proj[auv, seg]

    f0, f1, step = spec.fov[0], spec.fov[1], spec.beam_step
    alpha_a = torch.atan2(ay, ax)
    sweep = _wrap(torch.atan2(ay + ey, ax + ex) - alpha_a)  # signed angle subtended, |sweep| < pi
    # Intervals of length < pi live in (-2pi, 2pi); bring the one aliasing the detection range onto it.
    lo = alpha_a + sweep.clamp(max=0)
    hi = alpha_a + sweep.clamp(min=0)
    shift = torch.where(hi > f0 + _TWO_PI, -_TWO_PI, 0.0) + torch.where(lo < f1 - _TWO_PI, _TWO_PI, 0.0)
    lo, hi = lo + shift, hi + shift
    nx, ny = ax - proj * ex, ay - proj * ey  # foot of the perpendicular from the AUV to the segment's line
    phi_n = alpha_a + shift + _wrap(torch.atan2(ny, nx) - alpha_a)

    per_sector = spec.beams // spec.sectors
    first = torch.arange(spec.sectors, device=position.device, dtype=position.dtype) * per_sector  # [sectors]
    k_lo = torch.ceil((lo - f0) / step)[:, None].clamp(min=first)  # [pairs, sectors]
    k_hi = torch.floor((hi - f0) / step)[:, None].clamp(max=first + per_sector - 1)
    k_star = torch.round((phi_n - f0) / step)[:, None]
    k_best = torch.minimum(torch.maximum(k_star, k_lo), k_hi)
    # The beam is chosen by angle; its distance comes from the ray-line intersection, which stays well
    # conditioned at grazing incidence where p / cos(phi - phi_n) would not be in float32.
    theta = f0 + k_best * step
    ex, ey = ex[:, None], ey[:, None]
    denom = torch.cos(theta) * ey - torch.sin(theta) * ex
    valid = (k_lo <= k_hi) & (denom.abs() > 1e-12)
    dist = (ax[:, None] * ey - ay[:, None] * ex) / torch.where(valid, denom, torch.ones_like(denom))
    dist = torch.where(valid & (dist >= 0), dist, spec.max_range).clamp(max=spec.max_range)
    out = torch.full((near.shape[0], spec.sectors), spec.max_range, device=position.device, dtype=position.dtype)
    out.scatter_reduce_(0, auv[:, None].expand(-1, spec.sectors), dist, reduce="amin")
    return out.reshape(*lead, spec.sectors)


CASTERS = {"sector": cast_sectors, "beams": cast_beams}
