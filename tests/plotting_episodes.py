"""Hand-built episodes and artist lookups shared by the plotting tests (tests/test_plotting_*.py,
tests/test_envs_render.py)."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import to_rgb

from magaisil.data.episode import AgentTrajectory, Episode

STEPS = 50
SPEED = 1.5  # m per env step
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def straight_episode(steps: int = STEPS, episode: int = 0, y: float = 0.0, success: bool = True) -> Episode:
    """Leader from (18, y) and follower from (0, y) going +x along task1's first straight, 18 m apart."""
    t = np.arange(steps + 1, dtype=np.float32)
    agents = {}
    for name, group, x0 in (("leader_0", "leader", 18.0), ("follower_0", "follower", 0.0)):
        positions = np.stack([x0 + SPEED * t, np.full_like(t, y)], axis=1)
        follower = group == "follower"
        agents[name] = AgentTrajectory(
            agent=name,
            group=group,
            observations=np.zeros((steps, 8 if follower else 6), np.float32),
            actions=np.full(steps, 2, np.int64),
            eval_rewards=np.full(steps, 0.9 if follower else 1.0, np.float32),
            positions=positions,
            headings=np.zeros(steps + 1, np.float32),
            wall_distance=np.full(steps, 17.3 - abs(y), np.float32),
            leader_distance=np.full(steps, 18.0, np.float32) if follower else None,
            heading_deviation=np.full(steps, np.radians(5.0), np.float32) if follower else None,
        )
    return Episode(episode, "task1", "success" if success else "wall_collision", success, agents)


def lines_by_gid(ax, prefix: str) -> list:
    return [line for line in ax.lines if (line.get_gid() or "").startswith(prefix)]


def is_red(artist) -> bool:
    return to_rgb(artist.get_color()) == (1.0, 0.0, 0.0)
