"""The report's reader of MLflow runs (magaisil.report.runs): a run logged the current way (per-batch metrics
against frames, end reasons as named counts) and one logged the way runs before it were (per-batch metrics
against the episode count, end reasons as numeric codes) read back as the same curves, end reasons and
discriminator series, so the committed reports' sweeps and new sweeps go through one report."""

from __future__ import annotations

import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from mlflow.tracking import MlflowClient
from omegaconf import OmegaConf

from magaisil.data.demos import DemoStore
from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.data.rollout import EpisodeTracker
from magaisil.envs.core import END_REASONS
from magaisil.report import find_jobs
from magaisil.report.jobs import Job
from magaisil.report.runs import load_runs
from magaisil.training.checkpoint import load_checkpoint
from magaisil.training.seedrun import SeedRun
from magaisil.training.tracking import Tracker

REPO = Path(__file__).resolve().parents[1]
AGENTS = ["leader_0", "follower_0"]
FRAMES = 64  # a batch's frames
# Per batch: the episodes it finishes (end reason, leader return) and D on demonstration pairs. Batches 2 and
# 4 finish none, so in the old layout their D shares a step with the batch before (the later value wins).
BATCHES = [
    ([("leader_wall", 10.0), ("success", 50.0)], 0.40),
    ([], 0.45),
    ([("too_close", 12.0)], 0.50),
    ([], 0.55),
    ([("success", 60.0), ("success", 61.0), ("leader_wall", 14.0)], 0.60),
    ([("truncated", 30.0)], 0.65),
]


def episode(number: int, reason: str, leader_return: float) -> Episode:
    def traj(agent: str, group: str, ret: float) -> AgentTrajectory:
        return AgentTrajectory(
            agent=agent,
            group=group,
            observations=np.zeros((4, 3), np.float32),
            actions=np.zeros(4, np.int64),
            eval_rewards=np.full(4, ret / 4, np.float32),
            positions=np.zeros((5, 2), np.float32),
            headings=np.zeros(5, np.float32),
            wall_distance=np.full(4, 10.0, np.float32),
        )

    agents = {"leader_0": traj("leader_0", "leader", leader_return)}
    agents["follower_0"] = traj("follower_0", "follower", leader_return / 2)
    return Episode(number, "task1", reason, reason == "success", agents)


def write_current(uri: str, run_dir: Path) -> str:
    """The run as the training loop's SeedRun logs it now."""
    cfg = OmegaConf.create({"seed": 0, "run_dir": str(run_dir), "episodes": 7})
    store = DemoStore.load(REPO / "datasets" / "task1_suboptimal.pt")  # the shipped demonstrations
    slot = SimpleNamespace(cfg=cfg, index=0, seed=0, store=store)  # what SeedRun reads of it
    gen = torch.Generator()
    groups = {"leader": ["leader_0"], "follower": ["follower_0"]}
    episodes = EpisodeTracker("task1", groups, num_envs=1)
    run = SeedRun(slot, AGENTS, Tracker(uri, "exp", "current"), episodes, gen, gen.get_state())  # type: ignore[arg-type]
    run.tracker.set_tag("run_dir", str(run_dir))
    for ends, d in BATCHES:
        # what the collector's batch gave the tracker: its episodes, ending at frames 1, 2, ... of the batch
        run.episode_tracker.finished = run.episodes + len(ends)
        run.episode_tracker.end_frames = list(range(1, len(ends) + 1))
        for reason, ret in ends:
            run.record_episode(episode(run.episodes, reason, ret))
        run.batches += 1
        run.frames += FRAMES
        run.add_batch_row({"disc/d_expert_leader": d, "time/wall_s": float(run.batches)})
        run.flush_metrics()
    run.close_series()
    run.flush_metrics()
    run.tracker.end()
    return run.tracker.run_id


def write_old(uri: str, run_dir: Path) -> str:
    """The run as the loop logged it before: every metric a batch logs at the episodes finished so far."""
    t = Tracker(uri, "exp", "old")
    t.set_tag("run_dir", str(run_dir))
    rows, n = [], 0
    for b, (ends, d) in enumerate(BATCHES):
        for reason, ret in ends:
            row = {f"eval_return/{a}": ret / (1 if a == "leader_0" else 2) for a in AGENTS}
            row |= {"episode/success": float(reason == "success")}
            rows.append((n, row | {"episode/end_reason": float(END_REASONS.index(reason))}))
            n += 1
        rows.append((n, {"disc/d_expert_leader": d, "time/wall_s": float(b + 1)}))
    t.log_metrics(rows)
    t.end()
    return t.run_id


@pytest.fixture(scope="module")
def both(tmp_path_factory: pytest.TempPathFactory, empty_db: Path):
    root = tmp_path_factory.mktemp("runs")
    shutil.copy(empty_db, root / "mlflow.db")
    uri = f"sqlite:///{root}/mlflow.db"
    ids = write_current(uri, root / "current"), write_old(uri, root / "old")
    jobs = [
        Job((), root, "magaisil", "suboptimal", 0, root / name, "exp", uri, label=name)
        for name in ("current", "old")
    ]
    runs, missing = load_runs(jobs, root / "ckpt")
    assert missing == []
    return MlflowClient(uri), ids, runs


def test_both_layouts_read_as_the_same_run(both) -> None:
    _, _, (current, old) = both
    reasons = [END_REASONS.index(r) for ends, _ in BATCHES for r, _ in ends]
    for run in (current, old):
        assert run.end_reasons.tolist() == reasons  # episode by episode, in order
        assert run.curves["leader_0"].tolist() == [ret for ends, _ in BATCHES for _, ret in ends]
        assert run.success.tolist() == [float(r == END_REASONS.index("success")) for r in reasons]
        assert run.wall_s == len(BATCHES)
    # D by the episodes finished at its batch, the last batch's value where several share a count
    expected = [np.nan, np.nan, 0.45, 0.55, np.nan, np.nan, 0.60, 0.65]
    for run in (current, old):
        assert np.array_equal(run.disc["d_expert_leader"], expected, equal_nan=True)


def test_the_current_layout_names_end_reasons_and_gives_batches_distinct_steps(both) -> None:
    client, (current_id, _), _ = both
    metrics = client.get_run(current_id).data.metrics
    assert "episode.end_reason" not in metrics
    assert {k: v for k, v in metrics.items() if k.startswith("end.")} == {
        f"end.{r}": float(sum(r == e for ends, _ in BATCHES for e, _ in ends)) for r in END_REASONS[1:]
    }
    steps = [m.step for m in client.get_metric_history(current_id, "disc.d_expert_leader")]
    assert steps == [FRAMES * (b + 1) for b in range(len(BATCHES))]  # one value a step, each batch its own
    # one x-axis, frames: each episode at the frame it ended (its batch's start + its frame in the batch),
    # each batch at its last frame, with the episodes finished by then
    episodes = sorted((m.step, m.value) for m in client.get_metric_history(current_id, "progress.episodes"))
    expected, n = [], 0
    for b, (ends, _) in enumerate(BATCHES):
        for k in range(len(ends)):
            n += 1
            expected.append((FRAMES * b + k + 1, float(n)))
        expected.append((FRAMES * (b + 1), float(n)))
    assert episodes == expected and expected[:3] == [(1, 1.0), (2, 2.0), (64, 2.0)]


# ------------------------------------------------------------------ the runs of a sweep trained for real


def test_curves_are_read_back_from_mlflow(paper_sweep: Path, tmp_path: Path) -> None:
    """The report's learning curves equal each run's own history in its checkpoint, episode by episode."""
    runs, missing = load_runs(find_jobs(paper_sweep / "sweep"), tmp_path)
    assert missing == [] and len(runs) == 4
    for run in runs:
        assert run.checkpoint_source == "artifact"
        assert run.job.run_dir == run.job.job_dir.resolve() / f"seed{run.job.seed}"  # a batch's seed
        history = load_checkpoint(run.checkpoint)["history"]
        for agent in ("leader_0", "follower_0"):
            np.testing.assert_allclose(run.curves[agent], history[f"eval_return/{agent}"], rtol=1e-6)
        assert len(run.curves["leader_0"]) >= 6 and run.wall_s > 0
        # each episode's end, read from the named counts (end.<reason>), sums to the checkpoint's counts
        ends = load_checkpoint(run.checkpoint)["end_reasons"]
        assert not np.isnan(run.end_reasons).any()
        codes = run.end_reasons.astype(int).tolist()
        assert len(codes) == len(run.curves["leader_0"])
        assert {r: codes.count(END_REASONS.index(r)) for r in ends} == ends
        # the discriminator's series by the episodes finished at each batch: the last batch's is all of them
        assert run.disc and all(s.size == len(codes) + 1 for s in run.disc.values())
