"""The forward-looking sonar: 600 beams over [-60, 60] deg in 6 sectors, 33 m range (paper Sec. State
Representation). Each sector reports the shortest beam distance, ``max_range`` when nothing is hit.

Two casters compute the same numbers, each a :class:`Caster` registered in :data:`CASTERS` under the name
``sonar.caster`` selects:

* ``beams`` (:class:`BeamCaster`, :func:`cast_beams`), the reference: every beam against every segment
  (exact ray-segment intersection). Cost B x agents x beams x segments.
* ``sector`` (:class:`SectorCaster`, :func:`cast_sectors`), the fast one. A sector reading is a minimum
  over beams of a minimum over segments, and minima commute, so it is the minimum over segments of that
  segment's closest beam. Along a straight segment the hit distance along a ray at angle phi is
  ``p / cos(phi - phi_n)`` (p the distance to the segment's line, phi_n the direction of its foot), which
  grows with ``|phi - phi_n|``. So, per segment and sector, the closest beam is the beam nearest to phi_n
  inside the range of beams that hit the segment: O(1) work per (segment, sector) instead of O(beams), and
  the *same discrete beams* as the reference, so it matches it to float32 rounding (within 1e-4 m of a
  float64 cast, as the float32 reference is; a test checks 1e-4 m against a float64 reference on random
  poses, and agreement to 1e-9 m when both run in float64).

At small batches each torch op costs microseconds of dispatch whatever its size, so the fast caster is
built for few ops: :class:`Segments` holds the per-segment constants, :func:`proximity` computes the
AUV-to-segment geometry once per step for the sonar *and* the hull check, the angles come from one
``atan2`` in the world frame instead of a rotation per AUV, and constants are 0-dim tensors (a Python
number costs a conversion in every op). At large batches the layout is component-first and free of
``torch.where`` so that the elementwise kernels vectorise. :class:`SectorCaster` keeps all of it per world.

Beam k points at ``fov[0] + k * (fov[1] - fov[0]) / (beams - 1)``, so the outermost beams lie on the
detection range's edges: centred in a straight 30 m pipe they hit the walls at 15 / sin(60 deg) = 17.32 m,
the paper's "safe distance 17.3".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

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
            raise ValueError(
                f"sonar.beams ({self.beams}) must be a multiple of sonar.sectors ({self.sectors})"
            )
        if not (-math.pi < self.fov[0] < self.fov[1] < math.pi and self.fov[1] - self.fov[0] < math.pi):
            raise ValueError(
                f"sonar.fov must lie inside (-180, 180) deg and span less than 180 deg, got {self.fov}"
            )
        if self.max_range <= 0:
            raise ValueError(f"sonar.max_range must be > 0, got {self.max_range}")

    @property
    def beam_step(self) -> float:
        return (self.fov[1] - self.fov[0]) / (self.beams - 1)

    def beam_angles(
        self, device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32
    ) -> torch.Tensor:
        return self.fov[0] + torch.arange(self.beams, device=device, dtype=dtype) * self.beam_step


def _to_local(
    position: torch.Tensor, heading: torch.Tensor, segments: torch.Tensor
) -> tuple[torch.Tensor, ...]:
    """Segment endpoints in each AUV's frame: x forward, y to port. Shapes [..., S]."""
    c, s = torch.cos(heading)[..., None], torch.sin(heading)[..., None]
    ax = segments[:, 0, 0] - position[..., 0:1]
    ay = segments[:, 0, 1] - position[..., 1:2]
    bx = segments[:, 1, 0] - position[..., 0:1]
    by = segments[:, 1, 1] - position[..., 1:2]
    return c * ax + s * ay, c * ay - s * ax, c * bx + s * by, c * by - s * bx


def cast_beams(
    position: torch.Tensor, heading: torch.Tensor, segments: torch.Tensor, spec: SonarSpec
) -> torch.Tensor:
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


def _scalar(x: float, like: torch.Tensor) -> torch.Tensor:
    """A 0-dim operand on ``like``'s device: a Python number costs a conversion in every op it enters."""
    return torch.tensor(x, device=like.device, dtype=like.dtype)


class Segments:
    """A world's segments [S, 2, 2] with their per-segment constants, computed once, not sliced every cast.

    Vectors are stored component-first ([2, S]: x row, y row) so that every per-component op in a cast
    reads contiguous memory: at large batches that lets the elementwise kernels vectorise.
    """

    def __init__(self, segments: torch.Tensor) -> None:
        self.segments = segments
        edge = segments[:, 1] - segments[:, 0]
        length = edge.norm(dim=-1).clamp(min=1e-12)
        self.start = segments[:, 0].T.contiguous()  # [2, S]
        self.edge = edge.T.contiguous()  # [2, S]
        self.neg_edge = -self.edge
        self.inv_len2 = 1.0 / (length * length)  # [S]
        self.normal = torch.stack([edge[:, 1], -edge[:, 0]]) / length  # [2, S], unit, to the right of e
        self.direction = torch.atan2(edge[:, 1], edge[:, 0])  # [S], world angle of each segment
        self.zero, self.neg_one = _scalar(0.0, segments), _scalar(-1.0, segments)

    def __len__(self) -> int:
        return int(self.start.shape[1])


@dataclass
class Proximity:
    """N AUVs against S segments in the world frame: what the sonar and the hull check share."""

    w: torch.Tensor  # [2, N, S] from the AUV to the segment's start, component-first
    proj: torch.Tensor  # [N, S] (w . e) / |e|^2; the foot of the AUV on the segment's line is at -proj
    line: torch.Tensor  # [N, S] signed distance from the AUV to the segment's line, (w x e) / |e|
    distance: torch.Tensor  # [N, S] distance from the AUV to the segment (its closest point)


def proximity(position: torch.Tensor, segs: Segments) -> Proximity:
    """AUV-segment geometry for positions [N, 2]; rotation-free, so the same for every heading."""
    w = segs.start[:, None, :] - position.T[:, :, None]  # [2, N, S]
    wx, wy = w[0], w[1]  # indexing: cheaper than the unbind of tuple unpacking
    proj = torch.addcmul(wx * segs.edge[0], wy, segs.edge[1]) * segs.inv_len2
    line = torch.addcmul(wx * segs.normal[0], wy, segs.normal[1])
    closest = torch.addcmul(w, proj.clamp(segs.neg_one, segs.zero), segs.neg_edge[:, None, :])
    # hypot, not a norm over the outer axis, which is ~10x slower at large N
    return Proximity(w, proj, line, torch.hypot(closest[0], closest[1]))


class Caster(Protocol):
    """What the physics core asks of a sonar caster bound to one world's segments and one sonar.

    ``readings`` takes flat poses and may reuse the step's :class:`Proximity` (the hull check computes it
    anyway); calling the caster takes any leading dims. Every caster gives the same readings, to float32
    rounding, so the choice is one of speed only.
    """

    segs: Segments
    spec: SonarSpec

    def readings(
        self, position: torch.Tensor, heading: torch.Tensor, prox: Proximity | None = None
    ) -> torch.Tensor:
        """Readings [N, sectors] for position [N, 2] and heading [N]."""
        ...

    def __call__(self, position: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
        """Readings [..., sectors] for position [..., 2] and heading [...]."""
        ...


class SectorCaster:
    """:func:`cast_sectors` bound to one world and one sonar, with every constant tensor made once.

    ``prune_above``: past this many (AUV, segment) pairs on the CPU, only the pairs within range are
    processed (a ``nonzero``, gathers and a scatter, which pay off once the pairs outnumber the ops);
    below it, and always on accelerators (where ``nonzero`` would synchronise), every pair is, with no
    data-dependent shapes. Both give the same readings, except that a segment lying within float rounding
    of ``max_range`` may read ``max_range`` less a rounding error on the dense path.
    """

    def __init__(self, segments: torch.Tensor | Segments, spec: SonarSpec, prune_above: int = 2048) -> None:
        self.segs = segments if isinstance(segments, Segments) else Segments(segments)
        self.spec = spec
        like = self.segs.start
        self.prune_above = prune_above if like.device.type == "cpu" else math.inf
        f0, f1 = spec.fov
        per_sector = spec.beams // spec.sectors
        first = torch.arange(spec.sectors, device=like.device, dtype=like.dtype) * per_sector
        # Each sector's first and last beam index, shaped to broadcast over [N, S] pairs or a list of pairs.
        self.bounds = {
            2: (first[:, None, None], first[:, None, None] + (per_sector - 1)),
            1: (first[:, None], first[:, None] + (per_sector - 1)),
        }
        self.centre = _scalar((f0 + f1) / 2 - math.pi, like)  # the detection bisector, minus pi
        self.inv_step, self.neg_step = _scalar(1.0 / spec.beam_step, like), _scalar(-spec.beam_step, like)
        self.half, self.neg_half = _scalar(0.5, like), _scalar(-0.5, like)
        self.half_inv_step = _scalar(0.5 / spec.beam_step, like)
        self.centre_index_pi = _scalar((spec.beams - 1) / 2 - math.pi / spec.beam_step, like)
        self.pi, self.two_pi = _scalar(math.pi, like), _scalar(_TWO_PI, like)
        self.max_range, self.zero = _scalar(spec.max_range, like), self.segs.zero
        self.out_of_range = _scalar(2 * spec.max_range + 1e3, like)  # per beam index outside the interval
        self.direction_from_f0 = self.segs.direction - f0  # [S]

    def _distances(
        self,
        w: torch.Tensor,
        edge: torch.Tensor,
        neg_edge: torch.Tensor,
        proj: torch.Tensor,
        line: torch.Tensor,
        centre: torch.Tensor,
        psi: torch.Tensor,
    ) -> torch.Tensor:
        """Each pair's closest-beam distance per sector, [sectors, *pairs]; the pairs' dims broadcast.

        ``w``, ``edge``, ``neg_edge`` are component-first [2, *pairs]. ``centre``: world angle of each AUV's
        detection bisector minus pi; ``psi``: the segment's direction minus the AUV's heading and
        ``fov[0]``, so that ``psi - k * step`` is its angle to beam k.
        """
        end = w + edge
        foot = torch.addcmul(w, proj, neg_edge)
        vec = torch.stack([w, end, foot], dim=1)  # [2, 3, *pairs]
        ang = torch.atan2(vec[1], vec[0])  # [3, *pairs]: world angles of start, end and foot
        start = ang[0]
        rel = torch.remainder(ang[1:] - start + self.pi, self.two_pi) - self.pi
        sweep, to_foot = rel[0], rel[1]  # the angles from the start to the end and to the foot, each < pi
        # The bisector of the segment's angular interval, taken in the 2 pi branch nearest the detection
        # range's bisector: the only branch that can overlap the range, whose half-width is below pi / 2.
        # (The wrap's "+ pi" sits in ``centre`` and its "- pi" in ``centre_index_pi``.)
        mid = torch.remainder(torch.addcmul(start, sweep, self.half) - centre, self.two_pi)
        mid = torch.addcmul(self.centre_index_pi, mid, self.inv_step)  # in beam-index units from here on
        half = sweep.abs() * self.half_inv_step
        first, last = self.bounds[mid.dim()]
        k_lo = torch.ceil(mid - half).clamp(min=first)  # [sectors, *pairs]
        k_hi = torch.floor(mid + half).clamp(max=last)
        k_foot = torch.round(torch.addcmul(mid, torch.addcmul(to_foot, sweep, self.neg_half), self.inv_step))
        k_best = torch.clamp(k_foot, k_lo, k_hi)
        # The beam is chosen by angle; its distance comes from the ray-line intersection p / sin(psi - theta),
        # well conditioned at grazing incidence, where p / cos(phi - phi_n) would not be in float32. A beam
        # inside the segment's angular interval meets it ahead, so p and the sine share their sign: the
        # absolute values only guard rounding at degenerate poses (the AUV on the segment's line).
        dist = line.abs() / torch.sin(torch.addcmul(psi, k_best, self.neg_step)).abs_()
        # No beam of the sector inside the interval (k_lo > k_hi): push the pair out of range. Arithmetic,
        # not torch.where, which is ~30x slower per element on the CPU at large batches.
        return torch.addcmul(dist, (k_lo - k_hi).clamp_(min=self.zero), self.out_of_range)

    def readings(
        self, position: torch.Tensor, heading: torch.Tensor, prox: Proximity | None = None
    ) -> torch.Tensor:
        """Readings [N, sectors] for position [N, 2] and heading [N]; ``prox`` if already computed."""
        if prox is None:
            prox = proximity(position, self.segs)
        centre = heading + self.centre  # [N]
        n, s = prox.proj.shape
        segs = self.segs
        if n * s <= self.prune_above:
            dist = self._distances(
                prox.w,
                segs.edge[:, None, :],
                segs.neg_edge[:, None, :],
                prox.proj,
                prox.line,
                centre[:, None],
                self.direction_from_f0 - heading[:, None],
            )
            # fmin: a NaN (0 / 0 at a degenerate pose) reads max_range instead of poisoning the observation.
            return torch.fmin(dist.amin(dim=-1), self.max_range).T  # [sectors, N, S] -> [N, sectors]
        auv, seg = (prox.distance < self.max_range).nonzero(as_tuple=True)
        dist = self._distances(
            prox.w[:, auv, seg],
            segs.edge[:, seg],
            segs.neg_edge[:, seg],
            prox.proj[auv, seg],
            prox.line[auv, seg],
            centre[auv],
            self.direction_from_f0[seg] - heading[auv],
        )
        sectors = self.spec.sectors
        out = torch.full((sectors, n), self.spec.max_range, device=dist.device, dtype=dist.dtype)
        index = auv.expand(sectors, -1)
        return out.scatter_reduce_(1, index, torch.fmin(dist, self.max_range), reduce="amin").T

    def __call__(self, position: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
        """Readings [..., sectors] for position [..., 2] and heading [...]."""
        out = self.readings(position.reshape(-1, 2), heading.reshape(-1))
        return out.reshape(*heading.shape, self.spec.sectors)


class BeamCaster:
    """:func:`cast_beams` with the interface of :class:`SectorCaster` (it needs no shared geometry)."""

    def __init__(self, segments: torch.Tensor | Segments, spec: SonarSpec) -> None:
        self.segs = segments if isinstance(segments, Segments) else Segments(segments)
        self.spec = spec

    def readings(
        self, position: torch.Tensor, heading: torch.Tensor, prox: Proximity | None = None
    ) -> torch.Tensor:
        return cast_beams(position, heading, self.segs.segments, self.spec)

    def __call__(self, position: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
        return cast_beams(position, heading, self.segs.segments, self.spec)


def cast_sectors(
    position: torch.Tensor, heading: torch.Tensor, segments: torch.Tensor, spec: SonarSpec
) -> torch.Tensor:
    """Fast exact caster, same contract and same beams as :func:`cast_beams`.

    One-off calls build a :class:`SectorCaster`; the env keeps one per world.
    """
    return SectorCaster(segments, spec)(position, heading)


# The one registry of casters by their ``sonar.caster`` name; the env config validates against its keys.
CASTERS: dict[str, type[Caster]] = {"sector": SectorCaster, "beams": BeamCaster}


def make_caster(name: str, segments: torch.Tensor | Segments, spec: SonarSpec) -> Caster:
    """The caster registered as ``name``, bound to ``segments`` and ``spec``."""
    if name not in CASTERS:
        raise ValueError(f"sonar.caster must be one of {sorted(CASTERS)}, got {name!r}")
    return CASTERS[name](segments, spec)
