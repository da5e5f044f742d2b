"""Behaviour pins: six short fixed-seed runs (one per algorithm) whose outcome a refactor that is meant to
change nothing must reproduce, on any x86-64 CPU.

What is pinned, per run (16 episodes of Task I with the goal 22 m ahead, ~4 batches of updates):
- exactly, what is discrete: every episode's length in order, and how many episodes ended for each reason;
- within ``RTOL_RETURN`` (relative), the mean evaluation return of each agent over the episodes. The
  returns are float32 sums in the world; a different action in one episode moves them far more (by 4e-5
  to 1e-2 relative in every changed run measured below), so they pin the actions too;
- within ``RTOL_NETWORK`` (relative), the float64 sum of each trained network's parameters (actors,
  critics, GAIL's discriminators) in the final checkpoint: what a change of learning moves.

Why tolerances: a CPU's kernels (AVX512, AVX2 or none: ``ATEN_CPU_CAPABILITY``) round differently. Measured
on an AMD EPYC (torch 2.13.0+cpu), each capability in a fresh process, against the values
recorded on another CPU: native AVX2 and ``ATEN_CPU_CAPABILITY=avx2`` give identical numbers, and across
the recording CPU (its mean length and success), AVX2 and ``default`` the episodes' lengths and ends are
equal and the largest relative spreads are 8.6e-8 for a return (float32 rounding in the world's kernels)
and 2.9e-9 for a network sum. A real change moves the network sums by much more: a 1 % larger learning
rate (``algo.ppo.lr``, ``algo.bc_lr``) by 2.4e-5 to 8.6e-5, one behaviour-cloning step more (11 warm-start
steps instead of 10) by 4.0e-5 to 7.1e-4, one PPO epoch more (IPPO) by 3.6e-4, a 1 % larger discriminator
learning rate by 1.0e-5 (its discriminators' sum); none of them changes an episode's length or end.
``RTOL_NETWORK = 1e-7`` is 34x the widest spread and 100x below the smallest of those changes;
``RTOL_RETURN = 1e-6`` is 12x the returns' spread. ``test_a_real_change_fails_the_pin`` checks two of the
changes on every run.

The overrides pin every setting the numbers depend on, so a change of the *defaults* leaves them valid. A
change meant to alter learning re-records the pins in the same commit and says why:

    PYTHONPATH=. python tests/test_golden.py           # prints GOLDEN = {...} (all six runs, ~1 min)
    PYTHONPATH=. python tests/test_golden.py bc ippo   # only those runs' entries
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
from pathlib import Path
from typing import Any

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
NETWORKS = ("actors", "critics", "discriminators")  # those the algorithm has
EXACT = ("lengths", "end_reasons")
RTOL_RETURN = 1e-6  # relative; the measured spreads are in the module docstring
RTOL_NETWORK = 1e-7


def run_numbers(root: Path, algo: str, *extra: str) -> dict[str, Any]:
    """Train ``algo``'s pinned run (plus ``extra`` overrides) under ``root``; the numbers the pins hold."""
    overrides = [*RUN, f"algo={algo}", *OVERRIDES[algo], *extra, f"run_dir={root / 'run'}"]
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("train", overrides=[*overrides, f"mlflow.tracking_uri=sqlite:///{root}/mlflow.db"])
    with inside(root):
        (result,) = train(cfg)
    state = load_checkpoint(root / "run" / CHECKPOINT_NAME)
    out: dict[str, Any] = {
        "lengths": [int(n) for n in state["history"]["episode/length"]],
        "end_reasons": {r: n for r, n in state["end_reasons"].items() if n},
    }
    out |= {k: float(v) for k, v in result["last50"].items() if k.startswith("eval_return/")}
    for part in NETWORKS:
        if part in state["algorithm"]:
            params = state["algorithm"][part].values()
            out[part] = float(sum(v.double().sum() for v in params if v.is_floating_point()))
    return out


def mismatches(got: dict[str, Any], pinned: dict[str, Any]) -> dict[str, str]:
    """Each key whose value leaves its pin (discrete keys exactly, the others by their tolerance)."""
    if set(got) != set(pinned):
        return {"keys": f"{sorted(got)} != {sorted(pinned)}"}
    out = {}
    for key, want in pinned.items():
        if key in EXACT:
            if got[key] != want:
                out[key] = f"{got[key]} != {want}"
            continue
        rtol = RTOL_NETWORK if key in NETWORKS else RTOL_RETURN
        if not math.isclose(got[key], want, rel_tol=rtol, abs_tol=0.0):
            out[key] = f"{got[key]!r} != {want!r} (relative {abs(got[key] - want) / abs(want):.1e} > {rtol})"
    return out


# Re-recorded (the lengths, end reasons and discriminators' sums added) on the AMD EPYC of the
# docstring, native AVX2, torch 2.13.0+cpu; the returns, lengths and outcomes are those of the
# seed-batching recording. Then once more for the exact seed batches (each seed's networks on its own rows
# with a
# solo run's kernel calls, GAE per seed, the stable softplus of the GAIL reward): the parameter sums moved by
# <= 1e-9 relative, inside the tolerance, and every length, end reason and return is unchanged; the values
# are re-centred on the code that runs. They were re-recorded for the seed batching: the networks are
# seed-stacked and initialised from derived_seed(seed, name), and rollout actions, PPO minibatches and the
# penalty's pairs come from per-seed generators (tests/test_seed_batching checks a batch against solo runs).
GOLDEN: dict[str, dict[str, Any]] = {
    "magaisil": {
        "lengths": [15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 16, 15, 15, 15, 15],
        "end_reasons": {"success": 16},
        "eval_return/leader_0": 12.021584212779999,
        "eval_return/follower_0": 11.737039625644684,
        "actors": 414.1681518664118,
        "critics": 388.30365188251744,
        "discriminators": 388.18768609325707,
    },
    "magail": {
        "lengths": [15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 16, 15, 15, 16, 15],
        "end_reasons": {"success": 16},
        "eval_return/leader_0": 11.84413856267929,
        "eval_return/follower_0": 11.627533227205276,
        "actors": 412.7766217399949,
        "critics": 388.2148892356563,
        "discriminators": 388.34892931774084,
    },
    "gasil": {
        "lengths": [15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 16, 15, 15, 16, 15],
        "end_reasons": {"success": 16},
        "eval_return/leader_0": 11.84413856267929,
        "eval_return/follower_0": 11.627533227205276,
        "actors": 412.7766217399949,
        "critics": 388.2148892356563,
        "discriminators": 388.34892931774084,
    },
    "bc": {
        "lengths": [15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15],
        "end_reasons": {"success": 16},
        "eval_return/leader_0": 12.441351592540741,
        "eval_return/follower_0": 12.585607588291168,
        "actors": 421.4276082470751,
        "critics": 389.6750114320239,
    },
    "filtered_bc": {
        "lengths": [15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15],
        "end_reasons": {"success": 16},
        "eval_return/leader_0": 12.441351592540741,
        "eval_return/follower_0": 12.543853878974915,
        "actors": 420.49098669064824,
        "critics": 389.6750114320239,
    },
    "ippo": {
        "lengths": [15, 15, 16, 16, 16, 15, 15, 16, 15, 15, 15, 16, 15, 15, 16, 15],
        "end_reasons": {"success": 16},
        "eval_return/leader_0": 10.607191532850266,
        "eval_return/follower_0": 11.169374972581863,
        "actors": 409.60130348808525,
        "critics": 388.55369432294174,
    },
}


@pytest.mark.numerics
@pytest.mark.parametrize("algo", sorted(OVERRIDES))
def test_fixed_seed_run_is_unchanged(algo: str, tmp_path: Path, empty_db: Path) -> None:
    got = run_numbers(new_root(tmp_path, empty_db), algo)
    assert not mismatches(got, GOLDEN[algo]), (mismatches(got, GOLDEN[algo]), got)


# A 1 % larger learning rate, and one behaviour-cloning step more: each must leave the pin in a network
# sum, the part whose tolerance could hide a change of learning (neither changes an episode's outcome).
REAL_CHANGES = [("ippo", "algo.ppo.lr=0.000101"), ("bc", "algo.bc_warmstart_steps=11")]


@pytest.mark.parametrize(("algo", "change"), REAL_CHANGES)
def test_a_real_change_fails_the_pin(algo: str, change: str, tmp_path: Path, empty_db: Path) -> None:
    got = run_numbers(new_root(tmp_path, empty_db), algo, change)
    assert set(NETWORKS) & set(mismatches(got, GOLDEN[algo])), got


def record(algos: list[str]) -> str:
    """The GOLDEN literal for ``algos`` (ruff-formatted), each run in a fresh temporary root."""
    from mlflow.tracking import MlflowClient

    lines = ["GOLDEN: dict[str, dict[str, Any]] = {"]
    with tempfile.TemporaryDirectory() as tmp:
        template = Path(tmp) / "template.db"
        MlflowClient(f"sqlite:///{template}").search_experiments()
        for algo in algos:
            numbers = run_numbers(new_root(Path(tmp) / algo, template), algo)
            lines += [f'    "{algo}": {{', *(f'        "{k}": {json.dumps(v)},' for k, v in numbers.items())]
            lines.append("    },")
    return "\n".join([*lines, "}"])


if __name__ == "__main__":
    unknown = sorted(set(sys.argv[1:]) - set(OVERRIDES))
    if unknown:
        sys.exit(f"unknown algorithm(s) {unknown}; allowed: {sorted(OVERRIDES)}")
    print(record(sys.argv[1:] or list(OVERRIDES)))
