"""One finished episode of one environment, as plain numpy arrays.

This is the unit that plots draw, that trainers judge and that demonstrations are made of: the learner
and the expert recorder both turn their batched rollouts into :class:`Episode` objects, so every
consumer reads one format.
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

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


def save_episodes(path: str | Path, episodes: list[Episode]) -> Path:
    """Write episodes to one ``.npz`` (numpy arrays + a JSON index), atomically."""
    arrays: dict[str, np.ndarray] = {}
    index = []
    for k, ep in enumerate(episodes):
        agents = {}
        for name, traj in ep.agents.items():
            fields = {}
            for f in _ARRAY_FIELDS:
                value = getattr(traj, f)
                if value is not None:
                    key = f"e{k}/{name}/{f}"
                    arrays[key] = np.asarray(value)
                    fields[f] = key
            agents[name] = {"group": traj.group, "fields": fields}
        index.append(
            {
                "episode": ep.episode,
                "task": ep.task,
                "end_reason": ep.end_reason,
                "success": ep.success,
                "agents": agents,
            }
        )
    arrays["index"] = np.frombuffer(json.dumps(index).encode(), dtype=np.uint8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)
    return path


def load_episodes(path: str | Path) -> list[Episode]:
    """Read episodes written by :func:`save_episodes`; a damaged file raises ValueError naming it."""
    try:
        with np.load(path) as data:
            index = json.loads(bytes(data["index"]).decode())
            episodes = []
            for item in index:
                agents = {}
                for name, a in item["agents"].items():
                    kw = {f: data[key] for f, key in a["fields"].items()}
                    agents[name] = AgentTrajectory(agent=name, group=a["group"], **kw)
                episodes.append(
                    Episode(item["episode"], item["task"], item["end_reason"], item["success"], agents)
                )
    except (OSError, KeyError, ValueError, json.JSONDecodeError, zipfile.BadZipFile) as err:
        raise ValueError(f"cannot read episodes from {path}: {err}") from err
    return episodes


_ARRAY_FIELDS = (
    "observations",
    "actions",
    "eval_rewards",
    "positions",
    "headings",
    "wall_distance",
    "leader_distance",
    "heading_deviation",
)
