"""What the learned judge reads of a trajectory: per-episode summaries of what the person is shown.

The person judges an offer from its plot: the path in the pipe and the time series of the distance to the
wall, the follower's gap to the leader and its heading deviation. These summaries are of exactly those
series (plus the episode's length and how often the agent changed its action, from its (o, a) pairs); the
evaluation reward (``eval_rewards``), the demonstrations' returns and everything else an offer carries
for the simulated trainer are never read here, so the learned judge cannot learn from what a person
does not see (``tests/test_judges_learned.py`` poisons them).
"""

from __future__ import annotations

import numpy as np

from magaisil.data.episode import AgentTrajectory

# Per-episode summaries, in the order of the feature vector. Leaders have no leader gap nor heading
# deviation: those entries are 0 for them (a group's model only ever sees its own group's offers).
FEATURES = (
    "steps_per_100",
    "wall_mean",
    "wall_std",
    "wall_min",
    "wall_p10",
    "turn_rate",
    "action_switches",
    "gap_mean",
    "gap_std",
    "gap_min",
    "gap_max",
    "heading_abs_mean",
    "heading_abs_max",
)


def _stats(series: np.ndarray | None) -> tuple[float, float, float, float]:
    if series is None or not len(series):
        return 0.0, 0.0, 0.0, 0.0
    x = np.asarray(series, dtype=np.float64)
    return float(x.mean()), float(x.std()), float(x.min()), float(x.max())


def summarize(trajectory: AgentTrajectory) -> np.ndarray:
    """The feature vector (``FEATURES``) of one trajectory, from its plotted series and its actions only."""
    t = trajectory.length
    wall = np.asarray(trajectory.wall_distance, dtype=np.float64)
    wall_mean, wall_std, wall_min, _ = _stats(wall)
    wall_p10 = float(np.percentile(wall, 10)) if t else 0.0
    headings = np.asarray(trajectory.headings, dtype=np.float64)
    turns = np.angle(np.exp(1j * np.diff(headings))) if len(headings) > 1 else np.zeros(1)
    actions = np.asarray(trajectory.actions)
    switches = float(np.mean(actions[1:] != actions[:-1])) if t > 1 else 0.0
    gap_mean, gap_std, gap_min, gap_max = _stats(trajectory.leader_distance)
    deviation = trajectory.heading_deviation
    heading = np.abs(np.asarray(deviation, dtype=np.float64)) if deviation is not None else None
    heading_mean, _, _, heading_max = _stats(heading)
    return np.array(
        [
            t / 100.0,
            wall_mean,
            wall_std,
            wall_min,
            wall_p10,
            float(np.abs(turns).mean()),
            switches,
            gap_mean,
            gap_std,
            gap_min,
            gap_max,
            heading_mean,
            heading_max,
        ]
    )
