"""The training loop end to end: artifacts, MLflow, exact resume after a simulated crash, bad checkpoints.

Runs use a Task I whose goal is 22 m ahead of the leader: episodes last ~15 steps and mostly succeed, so
the stochastic simulated trainer (B-Pref beta) accepts some of them and a 40-pair pool swaps into the demo
store several times within a few batches: every part of MAGAISIL's state changes and must survive a resume.
"""

from __future__ import annotations

import json
import os
import re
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
from magaisil.training import loop, seedrun
from magaisil.training.checkpoint import (
    CHECKPOINT_NAME,
    FORMAT_VERSION,
    CheckpointError,
    load_checkpoint,
    save_checkpoint,
)
from magaisil.training.tracking import default_run_name

TINY = [
    "num_envs=4",
    "rollout_steps=16",
    "checkpoint_every=2",
    "torch_threads=1",
    "progress=false",
    "task.goal=[40.0,0.0]",
    "trainer.beta=0.001",
    "plot_every=0",
]
# Per algorithm, the small settings of the keys its schema has (a key it lacks would fail composition).
_BC = ["algo.bc_batch_size=64", "algo.bc_warmstart_steps=10"]
_GAIL = [*_BC, "algo.discriminator.batch_size=64", "algo.bc_on_swap_steps=5"]
TINY_ALGO = {
    "magaisil": [*_GAIL, "algo.pool_capacity=40"],
    "magail": _GAIL,
    "gasil": _GAIL,
    "bc": _BC,
    "filtered_bc": [*_BC, "algo.pool_capacity=40"],
    "ippo": [],
}


def tiny(*overrides: str) -> list[str]:
    """TINY plus the small algorithm settings of the algorithm ``overrides`` choose (default magaisil)."""
    algo = next((o.split("=", 1)[1] for o in overrides if o.startswith("algo=")), "magaisil")
    return [*TINY, *TINY_ALGO[algo]]


EPISODE_METRICS = (
    "eval_return.leader_0",
    "eval_return.follower_0",
    "episode.length",
    "episode.success",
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
                *tiny(*overrides),
                f"episodes={BUDGET}",
                f"run_dir={root / name}",
                f"mlflow.tracking_uri=sqlite:///{root}/mlflow.db",
                *overrides,
            ],
        )


def run(root: Path, name: str, *overrides: str) -> dict[str, Any]:
    with inside(root):
        results = train(make_cfg(root, name, *overrides))
    return results[0] if len(results) == 1 else results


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
    width = int.from_bytes(next((run_dir / "plots").glob("episode_*.png")).read_bytes()[16:20], "big")
    assert width == 12 * 100  # the 12-inch panel at plot_dpi
    saved = OmegaConf.load(run_dir / "config.yaml")
    assert saved.algo.name == "magaisil" and saved.algo.pool_capacity == 40 and saved.episodes == BUDGET

    decisions = [json.loads(line) for line in (run_dir / "decisions.jsonl").read_text().splitlines()]
    # leader + follower of every episode, once each; failed episodes are rejected unseen by the desk
    assert sorted(d["offer_id"] for d in decisions) == list(range(2 * n))
    assert {d["source"] for d in decisions} <= {"simulated", "unseen"}
    assert all(d["accepted"] is False for d in decisions if d["source"] == "unseen")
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
    # each episode's metrics at the frame it ended (one x-axis), with the episodes finished by then beside
    counts = dict(history(c, r.info.run_id, "progress.episodes"))
    ends = [s for s, _ in history(c, r.info.run_id, "episode.length")]
    assert len(ends) == n and ends == sorted(set(ends)) and 0 < ends[0] and ends[-1] <= result["frames"]
    assert [counts[s] for s in ends] == list(range(1, n + 1))
    for metric in EPISODE_METRICS:
        assert [s for s, _ in history(c, r.info.run_id, metric)] == ends, metric
    for agent in ("leader_0", "follower_0"):
        values = [v for _, v in history(c, r.info.run_id, f"eval_return.{agent}")]
        assert values == pytest.approx(state["history"][f"eval_return/{agent}"])
    assert len(history(c, r.info.run_id, "time.wall_s")) == result["batches"]
    # a batch's metrics at the frames so far (4 envs x 16 steps a batch), one value a step, the episodes
    # finished by then beside them
    frames = [64 * (i + 1) for i in range(result["batches"])]
    for metric in ("time.wall_s", "ppo.updates", "ppo.loss_objective_leader", "disc.d_expert_leader"):
        assert [s for s, _ in history(c, r.info.run_id, metric)] == frames, metric
    episodes_at = history(c, r.info.run_id, "progress.episodes")
    assert sorted({s for s, _ in episodes_at}) == sorted(set(frames) | set(ends)) and episodes_at[-1][1] == n
    assert all(a[1] <= b[1] for a, b in zip(episodes_at, episodes_at[1:]))
    assert history(c, r.info.run_id, "budget.episodes") == [(0, BUDGET)]
    for group in ("leader", "follower"):  # the BC warm start's last losses, before any frame
        [(step, loss)] = history(c, r.info.run_id, f"warmstart.loss_{group}")
        assert step == 0 and 0.0 < loss < 10.0
    # how episodes end, by name: counts per episode, the last ones the checkpoint's
    assert "episode.end_reason" not in r.data.metrics
    ends = {k.removeprefix("end."): v for k, v in r.data.metrics.items() if k.startswith("end.")}
    assert ends == {k: float(v) for k, v in state["end_reasons"].items()} and sum(ends.values()) == n
    assert r.info.run_name == default_run_name(run_dir) and r.info.run_name.endswith("/run")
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
    logged = [s for s, _ in history(c, run_id, "episode.length")]  # at the frames they ended, once each
    assert len(logged) == at_checkpoint["episodes"] and logged == sorted(set(logged))
    assert logged[-1] <= at_checkpoint["frames"]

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
    assert sa["desk"]["judge"] == sb["desk"]["judge"]
    for key in ("next_offer_id", "accepted", "decided"):
        assert sa["desk"][key] == sb["desk"][key] > 0, key
    assert (root_a / "A" / "decisions.jsonl").read_text() == (root / "B" / "decisions.jsonl").read_text()

    r = only_run(c)
    assert r.info.run_id == run_id and r.info.status == "FINISHED"
    ca = client(root_a)
    for metric in EPISODE_METRICS:
        points = history(c, run_id, metric)
        steps = [s for s, _ in points]
        assert len(steps) == b["episodes"] and steps == sorted(set(steps)), metric  # none lost, none twice
        assert points == history(ca, a["mlflow_run_id"], metric), metric  # at the same frames
    assert len(history(c, run_id, "time.wall_s")) == b["batches"]  # one point per batch, none twice
    state = ("pool.swaps", "pool.fill_leader", "judge.accepted", "end.success", "end.leader_wall")
    for metric in ("ppo.updates", *state, "disc.loss_discriminator_leader"):
        assert history(c, run_id, metric) == history(ca, a["mlflow_run_id"], metric), metric


NOISY = [  # ocean current and sonar noise: the environments' generator must be restored too
    "env.disturbance.current_velocity=[0.1,0.05]",
    "env.disturbance.current_noise_std=0.05",
    "env.disturbance.sonar_noise_std=0.2",
]


def assert_same_run(root_a: Path, a: dict[str, Any], root_b: Path, b: dict[str, Any], name_b: str) -> None:
    """Run B (crashed, then resumed) ended exactly as run A: counters, weights, store, MLflow curves."""
    for key in ("episodes", "batches", "frames", "last50", "demo_returns"):
        assert b[key] == a[key], key
    sa, sb = load_checkpoint(Path(a["run_dir"])), load_checkpoint(root_b / name_b)
    assert sa["history"] == sb["history"] and sa["end_reasons"] == sb["end_reasons"]
    assert_same_tensors(sa["store"]["groups"], sb["store"]["groups"], "store")
    for part in ("actors", "critics", "normalizers", "policy_optimizer"):
        assert_same_tensors(dict(sa["algorithm"][part]), dict(sb["algorithm"][part]), part)
    assert_same_tensors(sa["env_generator"], sb["env_generator"], "env_generator")
    ca, cb = client(root_a), client(root_b)
    for metric in (*EPISODE_METRICS, "ppo.updates", "ppo.loss_critic_leader"):
        points = history(cb, b["mlflow_run_id"], metric)
        assert [s for s, _ in points] == [s for s, _ in history(ca, a["mlflow_run_id"], metric)], metric
        assert points == history(ca, a["mlflow_run_id"], metric), metric  # none lost, none twice
    assert len(history(cb, b["mlflow_run_id"], "time.wall_s")) == b["batches"]


@pytest.mark.parametrize("algo", ["gasil", "ippo"])
def test_resume_is_exact_for_other_algorithms_with_disturbances(
    tmp_path: Path, empty_db: Path, algo: str
) -> None:
    # GASIL: a top-K above the 20 demonstration episodes, so that own episodes enter it and refresh the store
    setup = [f"algo={algo}", *NOISY, *(["algo.top_k=25"] if algo == "gasil" else [])]
    root_a = new_root(tmp_path / "a", empty_db)
    a = run(root_a, "A", *setup)
    root = new_root(tmp_path / "b", empty_db)
    crashed = run(root, "B", *setup, "stop_after_batches=3")
    assert crashed["status"] == "KILLED"
    b = run(root, "B", *setup, f"resume={root / 'B'}")
    assert b["status"] == "FINISHED"
    assert_same_run(root_a, a, root, b, "B")
    if algo == "gasil":
        sa, sb = load_checkpoint(root_a / "A"), load_checkpoint(root / "B")
        assert sa["algorithm"]["refreshes"] == sb["algorithm"]["refreshes"] > 0
        assert_same_tensors(dict(sa["algorithm"]["discriminators"]), dict(sb["algorithm"]["discriminators"]))
    quiet = run(new_root(tmp_path / "q", empty_db), "Q", *setup[:1], *setup[4:])  # disturbances matter
    assert quiet["last50"] != a["last50"]


def test_crash_between_metrics_write_and_checkpoint_logs_nothing_twice(
    uninterrupted: tuple[Path, dict[str, Any]], tmp_path: Path, empty_db: Path, monkeypatch
) -> None:
    """The second checkpoint fails after its metrics reached MLflow: the resumed run redoes batches 3-4
    from the first checkpoint and logs none of their points again."""
    root_a, a = uninterrupted
    root = new_root(tmp_path, empty_db)
    calls = []

    def failing_save(path, state):
        calls.append(state["counters"]["batches"])
        if len(calls) == 3:  # the start checkpoint, batch 2's, then batch 4's fails
            raise OSError("disk full")
        return save_checkpoint(path, state)

    monkeypatch.setattr(seedrun, "save_checkpoint", failing_save)
    with pytest.raises(OSError, match="disk full"):
        run(root, "B")
    monkeypatch.undo()
    assert calls == [0, 2, 4] and load_checkpoint(root / "B")["counters"]["batches"] == 2
    c = client(root)
    run_id = only_run(c).info.run_id
    assert c.get_run(run_id).info.status == "FAILED"
    assert len(history(c, run_id, "time.wall_s")) == 4  # batches 3 and 4 reached MLflow
    b = run(root, "B", f"resume={root / 'B'}")
    assert b["status"] == "FINISHED" and b["mlflow_run_id"] == run_id
    assert_same_run(root_a, a, root, b, "B")
    for metric in ("pool.swaps", "judge.accepted"):
        assert [s for s, _ in history(c, run_id, metric)] == [
            s for s, _ in history(client(root_a), a["mlflow_run_id"], metric)
        ]
    assert (root_a / "A" / "decisions.jsonl").read_text() == (root / "B" / "decisions.jsonl").read_text()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_action_streams_reach_the_checkpoint(tmp_path: Path, empty_db: Path) -> None:
    """On a GPU the rollout actions come from per-seed CUDA generators: their states are checkpointed."""
    root = new_root(tmp_path, empty_db)
    result = run(root, "gpu", "device=cuda", "episodes=4")
    state = load_checkpoint(result["run_dir"])["algorithm"]
    gen = torch.Generator(device="cuda")
    gen.set_state(state["action_generator"])
    assert torch.rand(2, device="cuda", generator=gen).shape == (2,)


def test_the_training_package_names_no_concrete_algorithm_or_judge() -> None:
    """The loop asks capabilities; a new algorithm or judge needs no edit here."""
    import magaisil.algorithms
    import magaisil.judges

    concrete = [*(c.__name__ for c in magaisil.algorithms.ALGORITHMS.values()), "MAGAISIL"]
    concrete += [c.__name__ for c in magaisil.judges.JUDGES.values()]
    concrete += [f'"{name}"' for name in (*magaisil.algorithms.ALGORITHMS, *magaisil.judges.JUDGES)]
    files = sorted((Path(loop.__file__).parent).glob("*.py"))
    assert [f.name for f in files] == [
        "build.py",
        "checkpoint.py",
        "interrupt.py",
        "loop.py",
        "metricqueue.py",
        "seedrun.py",
        "tracking.py",
    ]
    for f in files:
        text = f.read_text()
        assert [c for c in concrete if re.search(rf"(?<![\w.]){re.escape(c)}(?!\w)", text)] == [], f.name
        assert not re.search(r"from magaisil\.(algorithms|judges)\.\w+ import", text), f.name
    # the check finds what it looks for
    assert re.search(rf"(?<![\w.]){re.escape('MAGAISIL')}(?!\w)", "if isinstance(a, MAGAISIL):")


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
    with pytest.raises(CheckpointError, match=f"has format version 0, expected {FORMAT_VERSION}"):
        load_checkpoint(old)
    with pytest.raises(CheckpointError, match=f"has format version list, expected {FORMAT_VERSION}"):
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
