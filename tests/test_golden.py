"""Behaviour pins: short fixed-seed runs whose final numbers were re-recorded once for the seed batching of
issue 14 (every network initialised from its own per-seed stream, actions and minibatches drawn from
per-seed generators: the same method, other random numbers). A refactor that is meant to change nothing
must reproduce them bit for bit; a change that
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
PPO = [
    "algo.ppo.lr=0.0001",
    "algo.ppo.entropy_coeff=0.0",
    "algo.ppo.clip_epsilon=0.09",  # the paper's; IPPO's own default is 0.2 (conf/algo/ippo.yaml)
    "algo.ppo.lmbda=1.0",
    "algo.ppo.gamma=0.99",
]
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


# Re-recorded for issue 14 (seed batching): the networks are now seed-stacked and initialised from
# derived_seed(seed, name), and rollout actions, PPO minibatches and the penalty's pairs come from per-seed
# generators instead of the global one, so the numbers moved while the method did not
# (tests/test_seed_batching checks the batch against the solo run). 2-core CPU, torch 2.13.0+cpu.
GOLDEN: dict[str, dict[str, float]] = {
    "magaisil": {
        "eval_return/leader_0": 12.021584212779999,
        "eval_return/follower_0": 11.737039625644684,
        "episode/length": 15.0625,
        "episode/success": 1.0,
        "actors": 414.1681514429074,
        "critics": 388.303652195882,
    },
    "gasil": {
        "eval_return/leader_0": 11.84413856267929,
        "eval_return/follower_0": 11.627533227205276,
        "episode/length": 15.125,
        "episode/success": 1.0,
        "actors": 412.77662134962884,
        "critics": 388.21488958792906,
    },
    "bc": {
        "eval_return/leader_0": 12.441351592540741,
        "eval_return/follower_0": 12.585607588291168,
        "episode/length": 15.0,
        "episode/success": 1.0,
        "actors": 421.427608208578,
        "critics": 389.6750114320239,
    },
    "magail": {
        "eval_return/leader_0": 11.84413856267929,
        "eval_return/follower_0": 11.627533227205276,
        "episode/length": 15.125,
        "episode/success": 1.0,
        "actors": 412.77662134962884,
        "critics": 388.21488958792906,
    },
    "ippo": {
        "eval_return/leader_0": 10.607191532850266,
        "eval_return/follower_0": 11.169374972581863,
        "episode/length": 15.375,
        "episode/success": 1.0,
        "actors": 409.60130362738346,
        "critics": 388.5536942871513,
    },
    "filtered_bc": {
        "eval_return/leader_0": 12.441351592540741,
        "eval_return/follower_0": 12.543853878974915,
        "episode/length": 15.0,
        "episode/success": 1.0,
        "actors": 420.4909864677875,
        "critics": 389.6750114320239,
    },
}


@pytest.mark.parametrize("algo", sorted(OVERRIDES))
def test_fixed_seed_run_is_unchanged(algo: str, tmp_path: Path, empty_db: Path) -> None:
    root = new_root(tmp_path, empty_db)
    overrides = [*RUN, f"algo={algo}", *OVERRIDES[algo], f"run_dir={root / 'run'}"]
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("train", overrides=[*overrides, f"mlflow.tracking_uri=sqlite:///{root}/mlflow.db"])
    with inside(root):
        (result,) = train(cfg)
    got = {**{k: float(v) for k, v in result["last50"].items()}, **fingerprint(root / "run")}
    assert got == GOLDEN[algo]
