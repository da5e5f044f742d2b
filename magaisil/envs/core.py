"""The batched physics core shared by the TorchRL and the PettingZoo faces.

State is a few tensors of shape [B, A] (A = 1 leader + N followers), stepped with plain torch ops: no
Python loop over environments, agents, beams or segments. Agent 0 is the leader; follower ``i`` tracks
agent ``i`` (follower_0 the leader, follower_1 follower_0, ...): a chain, the natural extension of the
paper's leader-follower pair. Followers after the first spawn ``follower_spacing`` metres apart along the
centerline behind follower_0, heading along it. With ``env.start`` ranges, every reset moves each AUV's
start by its own seeded offset across the centerline and of heading (:meth:`FormationCore.reset`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from magaisil.envs.config import EnvConfig
from magaisil.envs.dynamics import make_dynamics
from magaisil.envs.geometry import Task, TaskError
from magaisil.envs.sonar import Segments, SonarSpec, make_caster, proximity
from magaisil.seeding import derived_seed

END_REASONS = (
    "running",
    "success",  # the leader reached the goal
    "truncated",  # time limit
    "collision",  # a hull reached a wall or an obstacle (any direction, the sonar only looks ahead)
    "leader_wall",  # d_L <= 2 (paper rule 1)
    "follower_wall",  # d_F <= 2 (paper rule 1)
    "too_close",  # g_F < 3 (paper rule 2)
    "too_far",  # g_F > 33 (paper rule 2)
    "heading_deviation",  # |a_F| >= pi/3 (paper rule 3)
)
REASON = {name: i for i, name in enumerate(END_REASONS)}
# Termination checks by precedence: a collision is reported before the sonar rules, a failure before success.
_RULES = (
    "collision",
    "leader_wall",
    "follower_wall",
    "too_close",
    "too_far",
    "heading_deviation",
    "success",
    "truncated",
)
LEADER_OBS, FOLLOWER_OBS = 6, 8


def wrap_angle(angle: torch.Tensor) -> torch.Tensor:
    """Wrap to (-pi, pi]."""
    return math.pi - torch.remainder(math.pi - angle, 2 * math.pi)


@dataclass
class StepOutput:
    """What one step returns; shapes [B, ...], booleans [B]."""

    leader_obs: torch.Tensor  # [B, 1, 6]
    follower_obs: torch.Tensor  # [B, N, 8]
    eval_reward: torch.Tensor  # [B, A]
    terminated: torch.Tensor  # [B] bool, success included: the episode is over for good
    truncated: torch.Tensor  # [B] bool, time limit
    success: torch.Tensor  # [B] bool
    end_reason: torch.Tensor  # [B] int64 index into END_REASONS, 0 while running
    done: torch.Tensor | None = None  # [B] bool, terminated | truncated


class FormationCore:
    """B leader-follower formations in one pipe, stepped together.

    Per-step work is a fixed set of batched torch ops; everything that does not change between steps
    (segment and centerline constants, the start observation, the rule tables, scalar operands as
    0-dim tensors) is made once here, since at small batches each op's dispatch, not its arithmetic, is
    the cost. State tensors are replaced, never written in place, so tensors handed out by ``step`` or read
    from the attributes stay valid after later steps and resets (TorchRL keeps them in rollouts).
    """

    def __init__(self, task: Task, cfg: EnvConfig, num_envs: int, device: torch.device | str = "cpu") -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.task, self.cfg, self.num_envs = task, cfg, num_envs
        self.device = torch.device(device)
        self.n_followers = cfg.num_followers
        self.n_agents = 1 + self.n_followers
        f32 = dict(device=self.device, dtype=torch.float32)
        self.segments = torch.tensor(task.segments, **f32)
        self.centerline = torch.tensor(task.centerline, **f32)
        cum = torch.tensor(task.centerline_lengths, **f32)
        self._cum = cum
        self.goal_arc = float(task.arc_length(task.goal[None])[0])
        self.dynamics = make_dynamics(cfg, self.device)  # env.dynamics.model: nomoto | manoeuvring
        s = cfg.sonar
        fov = (math.radians(s.fov[0]), math.radians(s.fov[1]))
        self.sonar = SonarSpec(fov, s.sectors, s.beams, s.max_range)
        self._cast = make_caster(s.caster, Segments(self.segments), self.sonar)
        self.target = torch.arange(self.n_followers, device=self.device)  # follower i tracks agent i
        start_pos, start_head = self._start_poses()
        self.start_position, self.start_heading = start_pos.to(**f32), start_head.to(**f32)
        self.current = torch.tensor(cfg.disturbance.current_velocity, **f32)
        # The disturbances' random streams: one generator, or one per equal chunk of environments when the
        # batch holds several training seeds (seed k owns environments [k B, (k + 1) B)).
        self.generators = [torch.Generator(device=self.device).manual_seed(0)]
        self._constants()
        self._start_constants()

        b, a = num_envs, self.n_agents
        self.position = torch.zeros(b, a, 2, **f32)
        self.heading = torch.zeros(b, a, **f32)
        self.yaw_rate = torch.zeros(b, a, **f32)
        self.steps = torch.zeros(b, dtype=torch.int64, device=self.device)
        self.sonar_readings = torch.zeros(b, a, s.sectors, **f32)
        self.leader_distance = torch.zeros(b, self.n_followers, **f32)
        self.heading_deviation = torch.zeros(b, self.n_followers, **f32)
        self.reset()

    def _constants(self) -> None:
        """Tensors every step reads: centerline pieces, rule tables, reward and limit scalars."""
        dev, cfg = self.device, self.cfg

        def const(x: float) -> torch.Tensor:
            return torch.tensor(x, device=dev, dtype=torch.float32)

        line = self.centerline
        self._line_start, self._line_edge = line[:-1].contiguous(), (line[1:] - line[:-1]).contiguous()
        self._line_neg_edge = -self._line_edge
        seg_len = self._line_edge.norm(dim=-1)
        self._line_len, self._line_inv_len2 = seg_len, 1.0 / (seg_len * seg_len)
        self._line_cum = self._cum[:-1]
        self._goal_arc = const(self.goal_arc)
        term, rew = cfg.termination, cfg.reward
        self._hull_radius, self._min_wall = const(cfg.dynamics.hull_radius), const(term.min_wall_distance)
        self._min_leader, self._max_leader = const(term.min_leader_distance), const(term.max_leader_distance)
        self._max_deviation = const(cfg.max_heading_deviation)
        self._max_steps, self._one_step = torch.tensor(cfg.max_steps, device=dev), torch.tensor(1, device=dev)
        self._safe, self._wall_scale = const(rew.safe_distance), const(rew.wall_scale)
        self._follow, self._follow_scale = const(rew.follow_distance), const(rew.follow_scale)
        self._deviation_scale = const(-3 / math.pi)
        self._track_weight, self._one, self._zero = const(rew.follower_track_weight), const(1.0), const(0.0)
        self._pi, self._two_pi = const(math.pi), const(2 * math.pi)
        dist = cfg.disturbance
        self._sonar_std, self._current_std = const(dist.sonar_noise_std), const(dist.current_noise_std)
        self._has_current = dist.current_noise_std > 0 or any(v != 0 for v in dist.current_velocity)
        # One column per condition, in the order of _RULES, then an always-true "running" column: the first
        # true column of a row names the end reason, with the rules' precedence for free.
        n = self.n_followers
        columns = {
            "collision": self.n_agents * len(self._cast.segs),
            "leader_wall": 1,
            "follower_wall": n,
            "too_close": n,
            "too_far": n,
            "heading_deviation": n,
            "success": 1,
            "truncated": 1,
        }
        reasons = [REASON[r] for r in _RULES for _ in range(columns[r])] + [REASON["running"]]
        self._column_reason = torch.tensor(reasons, device=dev)
        # The first true column is the least index among the true ones: an amin over where(fired, index,
        # last), in [0, last] by construction. Not argmax of the mask viewed as uint8, which inductor's
        # vectorised C++ kernel gets wrong (torch 2.13, AVX2): it accumulates 32 uint8 value
        # lanes against 8 int64 index lanes and returns a wrong column, or one out of range. int32, as
        # ATen's int64 amin is ~4x slower.
        self._column_index = torch.arange(len(reasons), device=dev, dtype=torch.int32)
        self._last_column = torch.tensor(len(reasons) - 1, device=dev, dtype=torch.int32)
        self._running = torch.ones(self.num_envs, 1, dtype=torch.bool, device=dev)
        # (done, terminated, truncated, success) per reason, [4, len(END_REASONS)].
        flags = [
            [r != "running", r not in ("running", "truncated"), r == "truncated", r == "success"]
            for r in END_REASONS
        ]
        self._flags = torch.tensor(flags, device=dev).T.contiguous()
        # The start is the same for every env: cast its observation once (noise is added per reset).
        self._start_sonar, self._start_distance, self._start_deviation, _ = self._sense(
            self.start_position[None], self.start_heading[None]
        )

    def _start_constants(self) -> None:
        """The start offsets' scales and each AUV's unit normal to the centerline at its start; their
        generators, seeded apart from the disturbances' (the same starts whatever the disturbances)."""
        st = self.cfg.start
        self._perturbed = st.perturbed
        self._start_scale = torch.tensor([st.lateral, math.radians(st.heading_deg)], device=self.device)
        _, direction = self.centerline_point(self.arc_length(self.start_position))
        self._start_normal = torch.stack([-direction[:, 1], direction[:, 0]], dim=-1)  # [A, 2], to port
        self.start_generators = self._generators([0], "starts")

    def _generators(self, seeds: list[int], stream: str) -> list[torch.Generator]:
        return [torch.Generator(device=self.device).manual_seed(derived_seed(x, stream)) for x in seeds]

    def start_offsets(self) -> torch.Tensor:
        """New draws [B, A, 2] of (lateral m, heading rad) offsets, uniform within ``env.start``'s ranges,
        each chunk of environments from its own start generator."""
        per, a = self.num_envs // len(self.start_generators), self.n_agents
        draws = [torch.rand(per, a, 2, generator=g, device=self.device) for g in self.start_generators]
        return (torch.cat(draws) * 2 - 1) * self._start_scale

    def _start_poses(self) -> tuple[torch.Tensor, torch.Tensor]:
        t = self.task
        pos = [t.leader_start.position, t.follower_start.position]
        head = [t.leader_start.heading, t.follower_start.heading]
        s0 = float(t.arc_length(np.asarray([t.follower_start.position]))[0])
        for i in range(1, self.n_followers):
            s = s0 - i * self.cfg.follower_spacing
            if s < self.cfg.dynamics.hull_radius + 1.0:
                raise TaskError(
                    f"{t.name}: num_followers={self.n_followers} does not fit: follower_{i} would spawn "
                    f"{s:.1f} m along the centerline, behind the pipe's start; extend the centerline "
                    "backwards"
                )
            p, h = t.point_on_centerline(s)
            pos.append((float(p[0]), float(p[1])))
            head.append(h)
        return torch.tensor(pos[: self.n_agents]), torch.tensor(head[: self.n_agents])

    def seed(self, seed: int | list[int]) -> None:
        """Seed the disturbances: an int for the whole batch, or a list, one seed per equal chunk."""
        seeds = [seed] if isinstance(seed, int) else [int(x) for x in seed]
        if not seeds or self.num_envs % len(seeds):
            raise ValueError(f"{len(seeds)} env seeds do not split {self.num_envs} environments evenly")
        self.generators = [torch.Generator(device=self.device).manual_seed(int(x)) for x in seeds]
        self.start_generators = self._generators(seeds, "starts")

    def _randn(self, *tail: int) -> torch.Tensor:
        """Standard normal draws [B, *tail], each chunk of environments from its own generator."""
        per = self.num_envs // len(self.generators)
        draws = [torch.randn(per, *tail, generator=g, device=self.device) for g in self.generators]
        return draws[0] if len(draws) == 1 else torch.cat(draws)

    # --- observations -------------------------------------------------------------------------------
    def _sense(self, position: torch.Tensor, heading: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """Noise-free sonar [B, A, sectors], g_F and a_F [B, N], and the AUV-segment distances [B, A * S]."""
        b = position.shape[0]
        flat = position.reshape(-1, 2)
        prox = proximity(flat, self._cast.segs)
        sonar = self._cast.readings(flat, heading.reshape(-1), prox).reshape(b, self.n_agents, -1)
        rel = position[:, :-1] - position[:, 1:]  # follower i (agent i + 1) to its target, agent i
        rx, ry = rel[..., 0], rel[..., 1]
        g = torch.hypot(rx, ry)
        # a_F = heading minus the bearing from the follower to the leader. The paper writes
        # atan2(y_F - y_L, x_F - x_L), the bearing from leader to follower, which reads pi when following
        # perfectly; we use the direction the follower must look in, so a_F = 0 when heading at the leader.
        a = heading[:, 1:] - torch.atan2(ry, rx)
        a = self._pi - torch.remainder(self._pi - a, self._two_pi)  # wrap_angle, to (-pi, pi]
        return sonar, g, a, prox.distance.view(b, -1)

    def _noisy(self, sonar: torch.Tensor) -> torch.Tensor:
        if self.cfg.disturbance.sonar_noise_std <= 0:
            return sonar
        noise = self._randn(*sonar.shape[1:])
        return torch.addcmul(sonar, noise, self._sonar_std).clamp(0.0, self.sonar.max_range)

    def _observe(self) -> torch.Tensor:
        """Refresh sonar, g_F and a_F of every env; returns the AUV-segment distances [B, A * S]."""
        sonar, g, a, distance = self._sense(self.position, self.heading)
        self.sonar_readings, self.leader_distance, self.heading_deviation = self._noisy(sonar), g, a
        return distance

    @property
    def leader_obs(self) -> torch.Tensor:
        # Contiguous, like follower_obs: a strided policy input can take another GEMM path in the policy
        # than a contiguous one and differ in the last bit, which breaks bit-exact resumes of training.
        return self.sonar_readings[:, :1].contiguous()

    @property
    def follower_obs(self) -> torch.Tensor:
        g, a = self.leader_distance[..., None], self.heading_deviation[..., None]
        return torch.cat([g, a, self.sonar_readings[:, 1:]], dim=-1)

    @property
    def wall_distance(self) -> torch.Tensor:
        """d: the shortest sector reading of each AUV, [B, A]."""
        return self.sonar_readings.amin(dim=-1)

    # --- reset / step -------------------------------------------------------------------------------
    def reset(self, mask: torch.Tensor | None = None) -> None:
        """Put the environments in ``mask`` (all if None) back at the start; the others are untouched.

        With ``env.start`` ranges, every reset draws each AUV's offsets (lateral and heading, per AUV:
        the follower's own misalignment to the leader is what a start should test) for the whole batch,
        and the environments in ``mask`` take theirs; without, the paper's start, observed once in
        ``__init__``."""
        b = self.num_envs
        if self._perturbed:
            off = self.start_offsets()
            start_pos = torch.addcmul(self.start_position, off[..., :1], self._start_normal)
            start_head = wrap_angle(self.start_heading + off[..., 1])
            start_sonar, start_distance, start_deviation, _ = self._sense(start_pos, start_head)
        else:
            start_pos, start_head = self.start_position.expand(b, -1, -1), self.start_heading.expand(b, -1)
            start_sonar = self._start_sonar.expand(b, -1, -1)
            start_distance, start_deviation = self._start_distance, self._start_deviation
        self.dynamics.reset(mask, start_head)  # the model's own state (manoeuvring)
        sonar = self._noisy(start_sonar)
        if mask is None:
            self.position = start_pos.clone()
            self.heading = start_head.clone()
            self.yaw_rate = torch.zeros_like(self.heading)
            self.steps = torch.zeros_like(self.steps)
            self.sonar_readings = sonar.clone()
            self.leader_distance = start_distance.expand(b, -1).clone()
            self.heading_deviation = start_deviation.expand(b, -1).clone()
            return
        m = mask.reshape(b, 1).to(device=self.device, dtype=torch.bool)
        m3 = m[..., None]
        self.position = torch.where(m3, start_pos, self.position)
        self.heading = torch.where(m, start_head, self.heading)
        self.yaw_rate = torch.where(m, 0.0, self.yaw_rate)
        self.steps = torch.where(m[:, 0], 0, self.steps)
        self.sonar_readings = torch.where(m3, sonar, self.sonar_readings)
        self.leader_distance = torch.where(m, start_distance, self.leader_distance)
        self.heading_deviation = torch.where(m, start_deviation, self.heading_deviation)

    def eval_rewards(self) -> torch.Tensor:
        """The paper's evaluation rewards of the current state, [B, A] (never used for learning)."""
        return self._rewards(self.wall_distance)

    def _rewards(self, d: torch.Tensor) -> torch.Tensor:
        wall = self._one - (d - self._safe).abs() / self._wall_scale
        track = torch.addcmul(
            (self._one - (self.leader_distance - self._follow).abs() / self._follow_scale).abs(),
            self.heading_deviation.abs(),
            self._deviation_scale,
        )
        return torch.cat([wall[:, :1], torch.lerp(wall[:, 1:], track, self._track_weight)], dim=-1)

    def arc_length(self, points: torch.Tensor) -> torch.Tensor:
        """Arc length of the projection of points [..., 2] onto the centerline."""
        rel = points[..., None, :] - self._line_start
        t = ((rel * self._line_edge).sum(-1) * self._line_inv_len2).clamp(self._zero, self._one)
        dist = torch.linalg.vector_norm(torch.addcmul(rel, t[..., None], self._line_neg_edge), dim=-1)
        i = dist.argmin(dim=-1, keepdim=True)
        return torch.addcmul(self._line_cum, t, self._line_len).gather(-1, i).squeeze(-1)

    def centerline_point(self, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Point [..., 2] and unit direction [..., 2] of the centerline at arc lengths ``s`` [...]."""
        cum = self._cum
        i = (torch.searchsorted(cum, s.contiguous(), right=True) - 1).clamp(0, cum.numel() - 2)
        a, b = self.centerline[i], self.centerline[i + 1]
        seg = b - a
        length = cum[i + 1] - cum[i]
        t = ((s - cum[i]) / length)[..., None]
        return a + t * seg, seg / length[..., None]

    def step(self, action: torch.Tensor) -> StepOutput:
        """Advance every environment by one step; action [B, A] int64 in [0, n_actions)."""
        current = None
        if self._has_current:
            noise = self._randn(1, 2)
            current = torch.addcmul(self.current, noise, self._current_std)
        self.position, self.heading, self.yaw_rate = self.dynamics.step(
            self.position, self.heading, self.yaw_rate, action, current
        )
        self.steps = self.steps + self._one_step
        # No tunnelling: EnvConfig.validate bounds a step's move below 2 hull radii, so a hull that crosses
        # a wall is within one hull radius of it at the end of some step.
        hull = self._observe() < self._hull_radius
        d = self.wall_distance
        g, a = self.leader_distance, self.heading_deviation
        fired = torch.cat(
            [  # in the order of _RULES, then "running"
                hull,
                d <= self._min_wall,  # the leader's column, then the followers'
                g < self._min_leader,
                g > self._max_leader,
                a.abs() >= self._max_deviation,
                (self.arc_length(self.position[:, 0]) >= self._goal_arc)[:, None],
                (self.steps >= self._max_steps)[:, None],
                self._running,
            ],
            dim=-1,
        )
        first = torch.where(fired, self._column_index, self._last_column).amin(-1)
        reason = torch.index_select(self._column_reason, 0, first)
        done, terminated, truncated, success = torch.index_select(self._flags, 1, reason)
        return StepOutput(
            leader_obs=self.leader_obs,
            follower_obs=self.follower_obs,
            eval_reward=self._rewards(d),
            terminated=terminated,
            truncated=truncated,
            success=success,
            end_reason=reason,
            done=done,
        )


def group_of(agent: str) -> str:
    """The group of an agent name: ``"follower_1" -> "follower"`` (names are ``<group>_<index>``)."""
    group, sep, index = agent.rpartition("_")
    if not sep or not group or not index.isdigit():
        raise ValueError(f"agent name must be '<group>_<index>', got {agent!r}")
    return group
