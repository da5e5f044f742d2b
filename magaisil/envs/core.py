"""The batched physics core shared by the TorchRL and the PettingZoo faces.

State is a few tensors of shape [B, A] (A = 1 leader + N followers), stepped with plain torch ops: no
Python loop over environments, agents, beams or segments. Agent 0 is the leader; follower ``i`` tracks
agent ``i`` (follower_0 the leader, follower_1 follower_0, ...): a chain, the natural extension of the
paper's leader-follower pair. Followers after the first spawn ``follower_spacing`` metres apart along the
centerline behind follower_0, heading along it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from magaisil.envs.config import EnvConfig
from magaisil.envs.dynamics import NomotoDynamics
from magaisil.envs.geometry import Task, TaskError
from magaisil.envs.sonar import CASTERS, SonarSpec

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
_RULES = ("collision", "leader_wall", "follower_wall", "too_close", "too_far", "heading_deviation", "success",
          "truncated")
LEADER_OBS, FOLLOWER_OBS = 6, 8


def wrap_angle(angle: torch.Tensor) -> torch.Tensor:
    """Wrap to (-pi, pi]."""
    return math.pi - torch.remainder(math.pi - angle, 2 * math.pi)


def point_segment_distance(points: torch.Tensor, segments: torch.Tensor) -> torch.Tensor:
    """Distance from points [..., 2] to each segment [S, 2, 2] -> [..., S]."""
    a, d = segments[:, 0], segments[:, 1] - segments[:, 0]
    rel = points[..., None, :] - a
    t = ((rel * d).sum(-1) / (d * d).sum(-1)).clamp(0.0, 1.0)
    return (rel - t[..., None] * d).norm(dim=-1)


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


class FormationCore:
    """B leader-follower formations in one pipe, stepped together."""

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
        self.dynamics = NomotoDynamics(cfg, self.device)
        s = cfg.sonar
        self.sonar = SonarSpec((math.radians(s.fov[0]), math.radians(s.fov[1])), s.sectors, s.beams, s.max_range)
        self._cast = CASTERS[s.caster]
        self.target = torch.arange(self.n_followers, device=self.device)  # follower i tracks agent i
        start_pos, start_head = self._start_poses()
        self.start_position, self.start_heading = start_pos.to(**f32), start_head.to(**f32)
        self.current = torch.tensor(cfg.disturbance.current_velocity, **f32)
        self._rule_reason = torch.tensor([REASON[r] for r in _RULES], device=self.device)
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(0)

        b, a = num_envs, self.n_agents
        self.position = torch.zeros(b, a, 2, **f32)
        self.heading = torch.zeros(b, a, **f32)
        self.yaw_rate = torch.zeros(b, a, **f32)
        self.steps = torch.zeros(b, dtype=torch.int64, device=self.device)
        self.sonar_readings = torch.zeros(b, a, s.sectors, **f32)
        self.leader_distance = torch.zeros(b, self.n_followers, **f32)
        self.heading_deviation = torch.zeros(b, self.n_followers, **f32)
        self.reset()

    def _start_poses(self) -> tuple[torch.Tensor, torch.Tensor]:
        t = self.task
        pos = [t.leader_start.position, t.follower_start.position]
        head = [t.leader_start.heading, t.follower_start.heading]
        s0 = float(t.arc_length(torch.tensor([t.follower_start.position]).numpy())[0])
        for i in range(1, self.n_followers):
            s = s0 - i * self.cfg.follower_spacing
            if s < self.cfg.dynamics.hull_radius + 1.0:
                raise TaskError(
                    f"{t.name}: num_followers={self.n_followers} does not fit: follower_{i} would spawn {s:.1f} m "
                    "along the centerline, behind the pipe's start; extend the centerline backwards"
                )
            p, h = t.point_on_centerline(s)
            pos.append((float(p[0]), float(p[1])))
            head.append(h)
        return torch.tensor(pos[: self.n_agents]), torch.tensor(head[: self.n_agents])

    def seed(self, seed: int) -> None:
        self.generator.manual_seed(int(seed))

    # --- observations -------------------------------------------------------------------------------
    def _observe(self, idx: torch.Tensor | None = None) -> None:
        """Refresh sonar, g_F and a_F, for all environments or only those in ``idx``."""
        pos = self.position if idx is None else self.position[idx]
        head = self.heading if idx is None else self.heading[idx]
        sonar = self._cast(pos, head, self.segments, self.sonar)
        std = self.cfg.disturbance.sonar_noise_std
        if std > 0:
            noise = torch.randn(sonar.shape, generator=self.generator, device=self.device) * std
            sonar = (sonar + noise).clamp(0.0, self.sonar.max_range)
        rel = pos[:, self.target] - pos[:, 1:]
        g = rel.norm(dim=-1)
        # a_F = heading minus the bearing from the follower to the leader. The paper writes
        # atan2(y_F - y_L, x_F - x_L), the bearing from leader to follower, which reads pi when following
        # perfectly; we use the direction the follower must look in, so a_F = 0 when heading at the leader.
        a = wrap_angle(head[:, 1:] - torch.atan2(rel[..., 1], rel[..., 0]))
        if idx is None:
            self.sonar_readings, self.leader_distance, self.heading_deviation = sonar, g, a
        else:
            self.sonar_readings[idx], self.leader_distance[idx], self.heading_deviation[idx] = sonar, g, a

    @property
    def leader_obs(self) -> torch.Tensor:
        return self.sonar_readings[:, :1]

    @property
    def follower_obs(self) -> torch.Tensor:
        return torch.cat(
            [self.leader_distance[..., None], self.heading_deviation[..., None], self.sonar_readings[:, 1:]], dim=-1
        )

    @property
    def wall_distance(self) -> torch.Tensor:
        """d: the shortest sector reading of each AUV, [B, A]."""
        return self.sonar_readings.amin(dim=-1)

    # --- reset / step -------------------------------------------------------------------------------
    def reset(self, mask: torch.Tensor | None = None) -> None:
        """Put the environments in ``mask`` (all if None) back at the start; the others are untouched."""
        if mask is None:
            self.position[:] = self.start_position
            self.heading[:] = self.start_heading
            self.yaw_rate.zero_()
            self.steps.zero_()
            self._observe()
            return
        idx = mask.nonzero().squeeze(-1)
        if idx.numel() == 0:
            return
        self.position[idx] = self.start_position
        self.heading[idx] = self.start_heading
        self.yaw_rate[idx] = 0.0
        self.steps[idx] = 0
        self._observe(idx)

    def eval_rewards(self) -> torch.Tensor:
        """The paper's evaluation rewards of the current state, [B, A] (never used for learning)."""
        r = self.cfg.reward
        d = self.wall_distance
        wall = 1 - (d - r.safe_distance).abs() / r.wall_scale
        track = -3 * self.heading_deviation.abs() / math.pi + (
            1 - (self.leader_distance - r.follow_distance).abs() / r.follow_scale
        ).abs()
        w = r.follower_track_weight
        return torch.cat([wall[:, :1], w * track + (1 - w) * wall[:, 1:]], dim=-1)

    def arc_length(self, points: torch.Tensor) -> torch.Tensor:
        """Arc length of the projection of points [..., 2] onto the centerline."""
        a, d = self.centerline[:-1], self.centerline[1:] - self.centerline[:-1]
        rel = points[..., None, :] - a
        t = ((rel * d).sum(-1) / (d * d).sum(-1)).clamp(0.0, 1.0)
        dist = (rel - t[..., None] * d).norm(dim=-1)
        i = dist.argmin(dim=-1, keepdim=True)
        seg_len = d.norm(dim=-1)
        return (self._cum[:-1][i] + t.gather(-1, i) * seg_len[i]).squeeze(-1)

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
        dist_cfg = self.cfg.disturbance
        if dist_cfg.current_noise_std > 0 or bool(self.current.any()):
            noise = torch.randn(self.num_envs, 1, 2, generator=self.generator, device=self.device)
            current = self.current + noise * dist_cfg.current_noise_std
        self.position, self.heading, self.yaw_rate = self.dynamics.step(
            self.position, self.heading, self.yaw_rate, action, current
        )
        self.steps += 1
        self._observe()
        term = self.cfg.termination
        d = self.wall_distance
        # No tunnelling: EnvConfig.validate bounds a step's move below 2 hull radii, so a hull that crosses
        # a wall is within one hull radius of it at the end of some step.
        hull = point_segment_distance(self.position, self.segments) < self.cfg.dynamics.hull_radius
        g, a = self.leader_distance, self.heading_deviation
        fired = torch.stack([  # in the order of _RULES: the first that fires is the reported reason
            hull.flatten(1).any(-1),
            d[:, 0] <= term.min_wall_distance,
            (d[:, 1:] <= term.min_wall_distance).any(-1),
            (g < term.min_leader_distance).any(-1),
            (g > term.max_leader_distance).any(-1),
            (a.abs() >= self.cfg.max_heading_deviation).any(-1),
            self.arc_length(self.position[:, 0]) >= self.goal_arc,
            self.steps >= self.cfg.max_steps,
        ], dim=-1)
        any_fired = fired.any(-1)
        reason = torch.where(any_fired, self._rule_reason[fired.to(torch.int8).argmax(-1)], 0)
        failed = any_fired & (reason != REASON["success"]) & (reason != REASON["truncated"])
        success = reason == REASON["success"]
        terminated = failed | success
        truncated = reason == REASON["truncated"]
        return StepOutput(
            leader_obs=self.leader_obs,
            follower_obs=self.follower_obs,
            eval_reward=self.eval_rewards(),
            terminated=terminated,
            truncated=truncated,
            success=success,
            end_reason=reason,
        )
