"""One finished episode of one environment, as plain numpy arrays.

This is the unit that plots draw, that trainers judge and that demonstrations are made of: the learner
and the expert recorder both turn their batched rollouts into :class:`Episode` objects, so every
consumer reads one format.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class AgentTrajectory:
    """What one AUV did during an episode; arrays have T rows (one per env step)."""

    agent: str  # "leader_0", "follower_0", ...
    group: str  # "leader" | "follower"
    observations: np.ndarray  # (T, obs_dim) float32, the observation the action was chosen on
    actions: np.ndarray  # (T,) int64 in [0, 5)
    eval_rewards: np.ndarray  # (T,) float32, paper Sec. Evaluation Metrics, never used for learning
    positions: np.ndarray  # (T + 1, 2) float32, world frame, including the final position
    headings: np.ndarray  # (T + 1,) float32, rad
    wall_distance: np.ndarray  # (T,) d = minimum sonar sector reading
    leader_distance: np.ndarray | None = None  # (T,) g_F, followers only
    heading_deviation: np.ndarray | None = None  # (T,) a_F in rad, followers only

    @property
    def length(self) -> int:
        return int(self.actions.shape[0])

    @property
    def eval_return(self) -> float:
        return float(self.eval_rewards.sum())


@dataclass
class Episode:
    """A finished episode: every agent's trajectory plus how it ended."""

    episode: int  # index among the finished episodes of a run (or of a demonstration set)
    task: str
    end_reason: str  # "success", "truncated", or the termination rule that fired (see envs.core)
    success: bool
    agents: dict[str, AgentTrajectory] = field(default_factory=dict)

    @property
    def length(self) -> int:
        return next(iter(self.agents.values())).length

    def eval_returns(self) -> dict[str, float]:
        return {name: traj.eval_return for name, traj in self.agents.items()}
