"""The training loop end to end: artifacts, MLflow, exact resume after a simulated crash, bad checkpoints.

Runs use a Task I whose goal is 22 m ahead of the leader: episodes last ~15 steps and mostly succeed, so
the stochastic simulated trainer (B-Pref beta) accepts some of them and a 40-pair pool swaps into the demo
store several times within a few batches: every part of MAGAISIL's state changes and must survive a resume.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
import torch
from hydra import compose, initialize_config_dir
from mlflow.tracking import MlflowClient
from omegaconf import DictConfig, OmegaConf

from magaisil.train import CONF_DIR, train
from magaisil.training.checkpoint import CHECKPOINT_NAME, CheckpointError, load_checkpoint, save_checkpoint

TINY = [
    "num_envs=4",
    "rollout_steps=16",
    "checkpoint_every=2",
    "torch_threads=1",
    "progress=false",
    "task.goal=[40.0,0.0]",
    "trainer.beta=0.001",
    "algo.pool_capacity=40",
    "algo.discriminator.batch_size=64",
    "algo.bc_batch_size=64",
    "algo.bc_warmstart_steps=10",
    "algo.bc_on_swap_steps=5",
    "plot_every=0",
]
EPISODE_METRICS = (
    "eval_return.leader_0",
    "eval_return.follower_0",
    "episode.length",
    "episode.success",
    "episode.end_reason",
)
BUDGET = 16  # episodes: 4 batches of 4 envs x 16 steps with the short goal


@contextmanager
def inside(path: Path) -> Iterator[Path]:
    """Run in ``path``: MLflow's artifact root (outputs/mlartifacts) is relative to the working directory."""
    old = Path.cwd()
    os.chdir(path)
    try:
        yield path
    finally:
        os.chdir(old)


def new_root(base: Path, empty_db: Path) -> Path:
    base.mkdir(parents=True, exist_ok=True)
    shutil.copy(empty_db, base / "mlflow.db")
    return base


def make_cfg(root: Path, name: str, *overrides: str) -> DictConfig:
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        return compose(
            "train",
            overrides=[
                *TINY,
                f"episodes={BUDGET}",
                f"run_dir={root / name}",
                f"mlflow.tracking_uri=sqlite:///{root}/mlflow.db",
                *overrides,
            ],
        )


def run(root: Path, name: str, *overrides: str) -> dict[str, Any]:
    with inside(root):
        return train(make_cfg(root, name, *overrides))


def client(root: Path) -> MlflowClient:
    return MlflowClient(f"sqlite:///{root}/mlflow.db")


def history(c: MlflowClient, run_id: str, metric: str) -> list[tuple[int, float]]:
    return sorted((m.step, m.value) for m in c.get_metric_history(run_id, metric))


def only_run(c: MlflowClient, experiment: str = "task1"):
    runs = c.search_runs([c.get_experiment_by_name(experiment).experiment_id])
    assert len(runs) == 1
    return runs[0]


def assert_same_tensors(a: Any, b: Any, where: str = "") -> None:
    """Nested dicts/lists of tensors and plain values are exactly equal."""
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.shape == b.shape and torch.equal(a, b), where
    elif isinstance(a, dict):
        assert sorted(a, key=str) == sorted(b, key=str), where
        for k in a:
            assert_same_tensors(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same_tensors(x, y, f"{where}[{i}]")
    else:
        assert a == b, where


# --- (a) end to end ---------------------------------------------------------------------------------------
def test_magaisil_run_writes_artifacts_and_one_complete_mlflow_run(tmp_path: Path, empty_db: Path) -> None:
    root = new_root(tmp_path, empty_db)
    result = run(root, "run", "plot_every=8")
    n = result["episodes"]
    assert result["status"] == "FINISHED"
    assert BUDGET <= n < BUDGET + 4  # the last batch may finish a few more than the budget
    run_dir = root / "run"
    for f in (
        "checkpoint.pt",
        "config.yaml",
        "decisions.jsonl",
        "plots/learning_curve_leader_0.png",
        "plots/learning_curve_follower_0.png",
    ):
        assert (run_dir / f).is_file(), f
    assert len(list((run_dir / "plots").glob("episode_*.png"))) == 2  # episodes 8 and 16 crossed
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in (run_dir / "plots").glob("*.png"))
    saved = OmegaConf.load(run_dir / "config.yaml")
    assert saved.algo.name == "magaisil" and saved.algo.pool_capacity == 40 and saved.episodes == BUDGET

    decisions = [json.loads(line) for line in (run_dir / "decisions.jsonl").read_text().splitlines()]
    assert [d["offer_id"] for d in decisions] == list(range(2 * n))  # leader + follower of every episode
    assert {d["source"] for d in decisions} == {"simulated"}
    accepted = sum(d["accepted"] is True for d in decisions)
    assert accepted > 0

    c = client(root)
    r = only_run(c)
    assert r.info.run_id == result["mlflow_run_id"]
    assert r.info.status == "FINISHED"
    assert r.data.params["algo.ppo.gamma"] == "0.99"
    assert r.data.params["algo.name"] == "magaisil"
    assert r.data.params["algo.pool_capacity"] == "40"
    assert r.data.tags["run_dir"] == str(run_dir.resolve())
    state = load_checkpoint(run_dir)
    for metric in EPISODE_METRICS:
        points = history(c, r.info.run_id, metric)
        assert [s for s, _ in points] == list(range(n)), metric
    for agent in ("leader_0", "follower_0"):
        values = [v for _, v in history(c, r.info.run_id, f"eval_return.{agent}")]
        assert values == pytest.approx(state["history"][f"eval_return/{agent}"])
    assert len(history(c, r.info.run_id, "time.wall_s")) == result["batches"]
    assert history(c, r.info.run_id, "judge.accepted")[-1][1] == accepted
    assert history(c, r.info.run_id, "pool.swaps")[-1][1] == len(state["algorithm"]["swaps"]) > 0
    ppo = history(c, r.info.run_id, "ppo.updates")
    assert all(v % 9 == 0 and v >= 9 for _, v in ppo)  # 9 PPO epochs of whole episodes' worth
    artifacts = {a.path for a in c.list_artifacts(r.info.run_id)}
    assert {"config.yaml", "plots", "checkpoint"} <= artifacts
    assert (root / "mlartifacts").is_dir()  # the artifacts went next to the store (root/mlflow.db)


# --- (b) resume -------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory: pytest.TempPathFactory, empty_db: Path) -> tuple[Path, dict[str, Any]]:
    root = new_root(tmp_path_factory.mktemp("uninterrupted"), empty_db)
    return root, run(root, "A")


@pytest.mark.parametrize("crash_after", [2, 3], ids=["at-checkpoint", "one-batch-past-checkpoint"])
def test_resumed_run_equals_the_uninterrupted_one(
    uninterrupted: tuple[Path, dict[str, Any]], tmp_path: Path, empty_db: Path, crash_after: int
) -> None:
    """Crash after batch 2 (right after its checkpoint) or after batch 3 (its metrics and trainer decisions
    are lost or logged past the checkpoint), resume to the same budget: everything equals run A."""
    root_a, a = uninterrupted
    root = new_root(tmp_path, empty_db)
    crashed = run(root, "B", f"stop_after_batches={crash_after}")
    assert crashed["status"] == "KILLED" and crashed["batches"] == crash_after
    c = client(root)
    run_id = crashed["mlflow_run_id"]
    assert c.get_run(run_id).info.status == "KILLED"
    at_checkpoint = load_checkpoint(root / "B")["counters"]
    assert at_checkpoint["batches"] == 2
    assert [s for s, _ in history(c, run_id, "episode.length")] == list(range(at_checkpoint["episodes"]))

    b = run(root, "B", f"resume={root / 'B'}")
    assert b["status"] == "FINISHED"
    assert b["mlflow_run_id"] == run_id
    for key in ("episodes", "batches", "frames", "last50", "demo_returns"):
        assert b[key] == a[key], key

    sa, sb = load_checkpoint(root_a / "A"), load_checkpoint(root / "B")
    assert sa["counters"]["batches"] == sb["counters"]["batches"] == a["batches"]
    assert sa["history"] == sb["history"]
    assert sa["end_reasons"] == sb["end_reasons"]
    assert_same_tensors(sa["store"]["groups"], sb["store"]["groups"], "store")
    assert sa["store"]["episode_returns"] == sb["store"]["episode_returns"]
    assert_same_tensors(sa["algorithm"]["pool"], sb["algorithm"]["pool"], "pool")
    assert any(p["data"] is not None for p in sa["algorithm"]["pool"]["pools"].values())
    assert len(sa["algorithm"]["swaps"]) > 0 and sa["algorithm"]["swaps"] == sb["algorithm"]["swaps"]
    for part in ("actors", "critics", "discriminators", "normalizers"):
        assert_same_tensors(dict(sa["algorithm"][part]), dict(sb["algorithm"][part]), part)
    assert sa["algorithm"]["judge"] == sb["algorithm"]["judge"]
    assert (root_a / "A" / "decisions.jsonl").read_text() == (root / "B" / "decisions.jsonl").read_text()

    r = only_run(c)
    assert r.info.run_id == run_id and r.info.status == "FINISHED"
    ca = client(root_a)
    for metric in EPISODE_METRICS:
        points = history(c, run_id, metric)
        assert [s for s, _ in points] == list(range(b["episodes"])), metric  # none lost, none duplicated
        assert points == history(ca, a["mlflow_run_id"], metric), metric
    assert len(history(c, run_id, "time.wall_s")) == b["batches"]  # one point per batch, none twice
    for metric in ("ppo.updates", "pool.swaps", "judge.accepted", "disc.loss_discriminator_leader"):
        assert history(c, run_id, metric) == history(ca, a["mlflow_run_id"], metric), metric


# --- (c) damaged checkpoints ------------------------------------------------------------------------------
def test_missing_checkpoint_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="no checkpoint at .*checkpoint.pt"):
        load_checkpoint(tmp_path)


def test_damaged_checkpoints_are_a_clear_error(tmp_path: Path) -> None:
    good = save_checkpoint(tmp_path / "good" / CHECKPOINT_NAME, {"weights": torch.randn(256, 64), "step": 3})
    assert load_checkpoint(good)["step"] == 3
    data = good.read_bytes()
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(data[: len(data) // 2])
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint at all")
    for path in (truncated, garbage):
        with pytest.raises(CheckpointError, match=f"checkpoint {path} is damaged or unreadable"):
            load_checkpoint(path)
    old = tmp_path / "old.pt"
    torch.save({"format_version": 0, "step": 1}, old)
    with pytest.raises(CheckpointError, match="has format version 0, expected 1"):
        load_checkpoint(old)
    with pytest.raises(CheckpointError, match="has format version list, expected 1"):
        torch.save([1, 2], old)
        load_checkpoint(old)


def test_resume_from_a_damaged_checkpoint_fails_before_training(tmp_path: Path, empty_db: Path) -> None:
    root = new_root(tmp_path, empty_db)
    (root / "B").mkdir()
    (root / "B" / CHECKPOINT_NAME).write_bytes(b"\x80\x02torn")
    with pytest.raises(CheckpointError, match="damaged or unreadable"):
        run(root, "B", f"resume={root / 'B'}")
    assert client(root).search_experiments(filter_string="name = 'task1'") == []


# --- (d) every algorithm ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("algo", "expected"),
    [
        ("magail", ("disc.loss_discriminator_leader", "ppo.loss_objective_follower", "ppo.updates")),
        (
            "gasil",
            (
                "disc.loss_discriminator_follower",
                "gasil.refreshes",
                "demos.mean_return_leader",
                "ppo.updates",
            ),
        ),
        ("bc", ("bc.loss_leader", "bc.loss_follower")),
        ("ippo", ("ppo.loss_objective_leader", "ppo.loss_critic_follower", "ppo.updates")),
    ],
)
def test_each_algorithm_trains_end_to_end(
    tmp_path: Path, empty_db: Path, algo: str, expected: tuple[str, ...]
) -> None:
    root = new_root(tmp_path, empty_db)
    result = run(root, algo, f"algo={algo}", "episodes=4")
    assert result["status"] == "FINISHED"
    assert 1 <= result["batches"] <= 2 and result["episodes"] >= 4
    r = only_run(client(root))
    assert r.info.status == "FINISHED" and r.data.params["algo.name"] == algo
    assert set(expected) <= set(r.data.metrics)
    assert not any(k.startswith(("judge.", "pool.")) for k in r.data.metrics)
    assert len(history(client(root), r.info.run_id, "episode.length")) == result["episodes"]
    assert (root / algo / CHECKPOINT_NAME).is_file() and not (root / algo / "decisions.jsonl").exists()
