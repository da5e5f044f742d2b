"""One seed's run (magaisil.training.seedrun.SeedRun) on its own: the env stream its checkpoint keeps, a
resume's new budget logged once, and how its MLflow run ends with the job. The full round trip through a
build is tests/test_training_build.py's; the MLflow rows it writes are tests/test_report_runs.py's."""

from __future__ import annotations

import shutil
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import torch
from mlflow.tracking import MlflowClient
from omegaconf import OmegaConf

from magaisil.data.demos import DemoStore
from magaisil.data.rollout import EpisodeTracker
from magaisil.training.checkpoint import load_checkpoint
from magaisil.training.seedrun import SeedRun
from magaisil.training.tracking import BUDGET, Tracker

REPO = Path(__file__).resolve().parents[1]
AGENTS = ["leader_0", "follower_0"]


class Slice:
    """The algorithm as a seed run sees it: its slice's state, and freezing it."""

    def __init__(self) -> None:
        self.frozen: list[int] = []

    def seed_state_dict(self, index: int) -> dict[str, Any]:
        return {"index": index}

    def freeze(self, index: int) -> None:
        self.frozen.append(index)


def seed_run(tmp_path: Path, empty_db: Path, episodes: int = 7) -> SeedRun:
    shutil.copy(empty_db, tmp_path / "mlflow.db")
    cfg = OmegaConf.create({"seed": 3, "run_dir": str(tmp_path / "run"), "episodes": episodes})
    store = DemoStore.load(REPO / "datasets" / "task1_suboptimal.pt")
    slot = SimpleNamespace(cfg=cfg, index=0, seed=3, store=store)  # what SeedRun reads of its slot
    tracker = Tracker(f"sqlite:///{tmp_path}/mlflow.db", "exp", "run")
    episodes_of = EpisodeTracker("task1", {"leader": AGENTS[:1], "follower": AGENTS[1:]}, 1)
    gen = torch.Generator().manual_seed(3)
    return SeedRun(slot, AGENTS, tracker, episodes_of, gen, gen.get_state())  # type: ignore[arg-type]


def test_a_checkpoint_keeps_the_stream_before_the_first_batch_the_live_one_then_the_frozen_one(
    tmp_path: Path, empty_db: Path
) -> None:
    run, algorithm = seed_run(tmp_path, empty_db), Slice()
    start = run.generator.get_state()
    torch.rand(3, generator=run.generator)  # the collector's first reset
    assert torch.equal(load_checkpoint(run.checkpoint(algorithm))["env_generator"], start)
    run.batches = 1
    live = run.generator.get_state()
    state = load_checkpoint(run.checkpoint(algorithm))
    assert torch.equal(state["env_generator"], live) and state["algorithm"] == {"index": 0}
    run.stop_training(algorithm)
    torch.rand(3, generator=run.generator)  # the batch's other seeds go on drawing
    assert algorithm.frozen == [0] and not run.training
    assert torch.equal(load_checkpoint(run.checkpoint(algorithm, closed=True))["env_generator"], live)
    run.end("FINISHED")


def test_a_new_budget_is_logged_once_at_the_frames_so_far(tmp_path: Path, empty_db: Path) -> None:
    run = seed_run(tmp_path, empty_db, episodes=9)
    run.frames = 640
    for _ in range(2):  # resumed twice before its next checkpoint: one point
        run.log_extension(saved_budget=5)
    assert run.tracker.history(BUDGET) == [(0, 5.0), (640, 9.0)]
    run.log_extension(saved_budget=9)  # the same budget: nothing to log
    assert run.tracker.history(BUDGET) == [(0, 5.0), (640, 9.0)]
    run.end("FINISHED")


def test_a_run_not_closed_ends_with_the_job_and_a_closed_one_keeps_its_end(
    tmp_path: Path, empty_db: Path
) -> None:
    run = seed_run(tmp_path, empty_db)
    run.end("INTERRUPTED")
    client = MlflowClient(run.tracker.tracking_uri)
    assert run.status == "INTERRUPTED" and client.get_run(run.tracker.run_id).info.status == "KILLED"
    run.status = "FINISHED"  # closed: the job's end changes nothing
    run.end("FAILED")
    assert run.status == "FINISHED" and client.get_run(run.tracker.run_id).info.status == "KILLED"
    assert run.summary(run.status)["seed"] == 3 and run.logged_upto == -1 and run.batches_logged == 0
