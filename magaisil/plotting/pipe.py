"""The pipe as every picture shows it (walls, start cap, obstacles, goal), and the evaluation metrics' guides.

One drawing function serves the trajectory figures and the env's frame renderer, so the two never disagree
on what the task looks like. The guide values come from the env config's ``reward`` section
(``conf/env/default.yaml``, paper Sec. Evaluation Metrics), the same numbers the evaluation reward uses.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Polygon

from magaisil.envs.geometry import Task

WALL_COLOR = "black"
OBSTACLE_FACE, OBSTACLE_EDGE = "0.6", "0.25"
MAX_STEP_REWARD = 1.0  # the best evaluation reward of one step, for the leader and the follower alike


def draw_pipe(
    ax: Axes, task: Task, *, lw: float = 1.5, goal_size: float = 15.0, water: str | None = None
) -> None:
    """Walls, the start cap, obstacles and the goal star of ``task`` into ``ax``; ``water`` fills the pipe."""
    if water is not None:
        pipe = np.concatenate([task.left_wall, task.right_wall[::-1]])
        ax.add_patch(Polygon(pipe, closed=True, facecolor=water, edgecolor="none", gid="water"))
    cap = np.stack([task.left_wall[0], task.right_wall[0]])
    for name, wall in (("left", task.left_wall), ("right", task.right_wall), ("cap", cap)):
        ax.plot(wall[:, 0], wall[:, 1], color=WALL_COLOR, lw=lw, gid=f"wall:{name}")
    for k, obstacle in enumerate(task.obstacles):
        ax.add_patch(
            Polygon(
                obstacle.corners(),
                closed=True,
                facecolor=OBSTACLE_FACE,
                edgecolor=OBSTACLE_EDGE,
                lw=lw / 2,
                gid=f"obstacle:{k}",
            )
        )
    ax.plot(
        task.goal[0],
        task.goal[1],
        ls="none",
        marker="*",
        ms=goal_size,
        color="gold",
        mec="black",
        mew=goal_size / 18,
        zorder=5,
        gid="goal",
    )


@lru_cache(maxsize=1)
def guides() -> dict[str, tuple[float, str]]:
    """quantity -> (value the evaluation reward favours, its legend text), from the env config."""
    from magaisil.envs.config import env_config

    reward = env_config().reward
    return {
        "wall_distance": (reward.safe_distance, f"safe distance {reward.safe_distance:g} m"),
        "leader_distance": (reward.follow_distance, f"follow distance {reward.follow_distance:g} m"),
        "heading_deviation": (0.0, "0 deg"),
        "eval_reward": (MAX_STEP_REWARD, f"maximum {MAX_STEP_REWARD:g} per step"),
    }
