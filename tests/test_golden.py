"""Behaviour pins: short fixed-seed runs whose final numbers were recorded before the redesign of issue 10
(commit 0b87488). A refactor that is meant to change nothing must reproduce them bit for bit; a change that
is meant to alter learning re-records them in the same commit and says why.

The overrides pin every setting the numbers depend on, so a change of the *defaults* leaves them valid.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from test_training_loop import new_root, run

from magaisil.training.checkpoint import CHECKPOINT_NAME, load_checkpoint

PINNED = [
    "algo.ppo.lr=0.0001",
    "algo.ppo.entropy_coeff=0.0",
    "algo.discriminator.gradient_penalty=1.0",
    "algo.discriminator.lr=0.0003",
    "algo.bc_lr=0.001",
]


def fingerprint(run_dir: Path) -> dict[str, float]:
    """Exact sums of the trained actors' and critics' parameters (float64) from the final checkpoint."""
    state = load_checkpoint(run_dir / CHECKPOINT_NAME)["algorithm"]
    out = {}
    for part in ("actors", "critics"):
        out[part] = float(sum(v.double().sum() for v in state[part].values() if v.is_floating_point()))
    return out


# Recorded at commit 0b87488 (before the redesign), 2-core CPU, torch 2.13.0+cpu.
GOLDEN: dict[str, dict[str, float]] = {
    "magaisil": {
        "eval_return/leader_0": 12.691669464111328,
        "eval_return/follower_0": 12.576238453388214,
        "episode/length": 15.0,
        "episode/success": 1.0,
        "actors": 395.3836733889366,
        "critics": 399.4793663408018,
    },
    "gasil": {
        "eval_return/leader_0": 12.662588596343994,
        "eval_return/follower_0": 12.540647268295288,
        "episode/length": 15.0,
        "episode/success": 1.0,
        "actors": 395.247010355885,
        "critics": 399.0456593099516,
    },
    "ippo": {
        "eval_return/leader_0": 12.107431888580322,
        "eval_return/follower_0": 12.45777827501297,
        "episode/length": 15.125,
        "episode/success": 1.0,
        "actors": 395.1457318604207,
        "critics": 399.53397397517256,
    },
}


@pytest.mark.parametrize("algo", ["magaisil", "gasil", "ippo"])
def test_fixed_seed_run_is_unchanged(algo: str, tmp_path: Path, empty_db: Path) -> None:
    root = new_root(tmp_path, empty_db)
    result = run(root, "run", f"algo={algo}", *PINNED)
    got = {**{k: float(v) for k, v in result["last50"].items()}, **fingerprint(root / "run")}
    assert got == GOLDEN[algo]
