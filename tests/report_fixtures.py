"""What the report tests share: the tiny paper sweep trained for real through the CLI, and synthetic rows.

The sweep is conf/experiment/paper.yaml cut down to two of its pairs (MAGAISIL-suboptimal, MAGAIL-optimal),
two seeds and six episodes, with the basic launcher; it runs with the working directory in a temporary
folder so its MLflow store and artifacts stay out of the repository. tests/conftest.py trains it once per
test session (the ``paper_sweep`` fixture) for tests/test_report_{cli,jobs,runs}.py.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from magaisil.report import Row, summarize
from magaisil.train import CONF_DIR

REPO = Path(CONF_DIR).parent
PNG = b"\x89PNG\r\n\x1a\n"
TINY = [
    "episodes=6",
    "num_envs=2",
    "rollout_steps=24",
    "algo.bc_warmstart_steps=10",
    "algo.bc_batch_size=64",
    "plot_every=0",
    "task.goal=[40.0,0.0]",
    "algo.discriminator.batch_size=64",
]
PAIRS = ("magaisil_suboptimal", "magail_optimal")
TASK_FIGURES = (
    "trajectories.png",
    "wall_distance_leader_0.png",
    "wall_distance_follower_0.png",
    "leader_distance_follower_0.png",
    "heading_deviation_follower_0.png",
)
ROW = re.compile(r"^\| [^|]+ \| `([\w.-]+)` \| (Task I|Task II|Task III) \| (\d+) \|", re.M)


def train_tiny_sweep(root: Path) -> Path:
    """The preset as `make experiment` runs it (no --multirun: the preset sets hydra.mode), made tiny, in
    ``root`` (its MLflow store, and the jobs under root/sweep)."""
    cmd = [
        sys.executable,
        "-m",
        "magaisil.train",
        "+experiment=paper",
        "hydra/launcher=basic",
        f"+combo={','.join(PAIRS)}",
        "seeds=[0,1]",
        *TINY,
        f"mlflow.tracking_uri=sqlite:///{root}/mlflow.db",
        f"hydra.sweep.dir={root}/sweep",
    ]
    proc = subprocess.run(
        cmd,
        cwd=root,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    return root


AGENTS = ("leader_0", "follower_0")
LEVELS = {"optimal": {"leader": 200.0, "follower": 180.0}, "suboptimal": {"leader": 150.0, "follower": 140.0}}
GOOD_OPT = ([200.0, 201.0, 199.0], [180.0, 181.0, 179.0])  # MAGAIL-optimal at the optimal demos' level


def synthetic(
    label: str,
    leader: list[float],
    follower: list[float],
    *,
    task: str = "task1",
    train: tuple[list[float], list[float]] | None = None,
    success: float = 1.0,
) -> Row:
    """A row with these per-seed greedy returns; training returns (and flat 60-episode curves) alike."""
    greedy = dict(zip(AGENTS, (leader, follower)))
    trained = dict(zip(AGENTS, train)) if train is not None else greedy
    return Row(
        label=label,
        task=task,
        seeds=len(leader),
        returns={a: summarize(v) for a, v in greedy.items()},
        success_rate=success,
        episodes=len(leader),
        final={a: summarize(v) for a, v in trained.items()},
        curves={a: np.repeat(np.asarray(v)[:, None], 60, axis=1) for a, v in trained.items()},
    )
