"""Behaviour pins: short fixed-seed runs whose final numbers were recorded before the redesign of issue 10
(commit 0b87488). A refactor that is meant to change nothing must reproduce them bit for bit; a change that
is meant to alter learning re-records them in the same commit and says why.

The overrides pin every setting the numbers depend on, so a change of the *defaults* leaves them valid.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from test_training_loop import inside, new_root

from magaisil.train import CONF_DIR, train
from magaisil.training.checkpoint import CHECKPOINT_NAME, load_checkpoint

# The short run of tests/test_training_loop.py (Task I with the goal 22 m ahead: ~15-step episodes, 16 of
# them), with every learning setting written out: the recorded numbers hold whatever the defaults become.
RUN = [
    "num_envs=4",
    "rollout_steps=16",
    "checkpoint_every=2",
    "torch_threads=1",
    "progress=false",
    "task.goal=[40.0,0.0]",
    "plot_every=0",
    "episodes=16",
]
PPO = ["algo.ppo.lr=0.0001", "algo.ppo.entropy_coeff=0.0"]
BC = ["algo.bc_lr=0.001", "algo.bc_batch_size=64"]
GAIL = [
    *PPO,
    *BC,
    "algo.discriminator.gradient_penalty=1.0",
    "algo.discriminator.lr=0.0003",
    "algo.discriminator.batch_size=64",
    "algo.bc_warmstart_steps=10",
    "algo.bc_on_swap_steps=5",
]
OVERRIDES = {
    "magaisil": [*GAIL, "trainer.beta=0.001", "algo.pool_capacity=40"],
    "magail": GAIL,
    "gasil": GAIL,
    "bc": [*BC, "algo.bc_warmstart_steps=10"],
    "filtered_bc": [*BC, "algo.bc_warmstart_steps=10", "trainer.beta=0.001", "algo.pool_capacity=40"],
    "ippo": PPO,
}


def fingerprint(run_dir: Path) -> dict[str, float]:
    """Exact sums of the trained actors' and critics' parameters (float64) from the final checkpoint."""
    state = load_checkpoint(run_dir / CHECKPOINT_NAME)["algorithm"]
    out = {}
    for part in ("actors", "critics"):
        out[part] = float(sum(v.double().sum() for v in state[part].values() if v.is_floating_point()))
    return out


# Recorded at commit 0b87488 (before the redesign), 2-core CPU, torch 2.13.0+cpu; bc and magail there too.
# ippo and filtered_bc: recorded when issue 9 made IPPO start from scratch (no BC warm start) and added
# filtered BC.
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
    "bc": {
        "eval_return/leader_0": 12.786517024040222,
        "eval_return/follower_0": 12.801971316337585,
        "episode/length": 15.0,
        "episode/success": 1.0,
        "actors": 391.8462592384676,
        "critics": 398.5471175345592,
    },
    "magail": {
        "eval_return/leader_0": 12.662588596343994,
        "eval_return/follower_0": 12.540647268295288,
        "episode/length": 15.0,
        "episode/success": 1.0,
        "actors": 395.247010355885,
        "critics": 399.0456593099516,
    },
    "ippo": {
        "eval_return/leader_0": 11.141215826335706,
        "eval_return/follower_0": 11.561959015695672,
        "episode/length": 15.263157894736842,
        "episode/success": 0.8947368421052632,
        "actors": 394.75427682678037,
        "critics": 399.7328618377287,
    },
    "filtered_bc": {
        "eval_return/leader_0": 12.786517024040222,
        "eval_return/follower_0": 12.6399866938591,
        "episode/length": 15.0,
        "episode/success": 1.0,
        "actors": 393.78640416511917,
        "critics": 398.5471175345592,
    },
}


@pytest.mark.parametrize("algo", sorted(OVERRIDES))
def test_fixed_seed_run_is_unchanged(algo: str, tmp_path: Path, empty_db: Path) -> None:
    root = new_root(tmp_path, empty_db)
    overrides = [*RUN, f"algo={algo}", *OVERRIDES[algo], f"run_dir={root / 'run'}"]
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("train", overrides=[*overrides, f"mlflow.tracking_uri=sqlite:///{root}/mlflow.db"])
    with inside(root):
        result = train(cfg)
    got = {**{k: float(v) for k, v in result["last50"].items()}, **fingerprint(root / "run")}
    assert got == GOLDEN[algo]
