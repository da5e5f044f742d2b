"""One x-axis per MLflow run: a seed logs its episodes' metrics at the frame each ended (env b's step t of a
[B, T] batch is frame t B + b + 1 of it), with the episodes finished by then, like its batches' metrics;
the report (:func:`magaisil.report.runs.metric_series`) reads such a store and one logged the old way
(episodes at their number) as the same per-episode curves; a run started the old way stays on its axis."""

from __future__ import annotations

import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch
from mlflow.tracking import MlflowClient
from omegaconf import OmegaConf
from torchrl.collectors import RandomPolicy

from magaisil import make_env
from magaisil.data.demos import DemoStore
from magaisil.data.rollout import EpisodeTracker
from magaisil.report.runs import metric_series
from magaisil.training.seedrun import EPISODES, FRAMES, SeedRun, metrics_step
from magaisil.training.tracking import Tracker

REPO = Path(__file__).resolve().parents[1]
AGENTS = ["leader_0", "follower_0"]
B, T = 2, 8  # envs, steps a batch: 16 frames


def batches(n: int) -> list:
    """``n`` [B, T] batches of random actions, episodes of at most 3 steps, as a collector gives them."""
    env = make_env(num_envs=B, max_steps=3, seed=0)
    torch.manual_seed(0)
    policy, td, out = RandomPolicy(env.full_action_spec), env.reset(), []
    for _ in range(n):
        steps = []
        for _ in range(T):
            step, td = env.step_and_maybe_reset(policy(td))
            steps.append(step)
        out.append(torch.stack(steps, dim=1))
    return out


def seed_run(uri: str, run_dir: Path, state: dict | None = None) -> SeedRun:
    cfg = OmegaConf.create({"seed": 0, "run_dir": str(run_dir), "episodes": 100})
    store = DemoStore.load(REPO / "datasets" / "task1_suboptimal.pt")
    slot = SimpleNamespace(cfg=cfg, index=0, seed=0, store=store)  # what SeedRun reads of its slot
    tracker = Tracker(uri, "exp", run_dir.name, asynchronous=False)
    episodes_of = EpisodeTracker("task1", {"leader": AGENTS[:1], "follower": AGENTS[1:]}, B)
    gen = torch.Generator().manual_seed(0)
    return SeedRun(slot, AGENTS, tracker, episodes_of, gen, gen.get_state(), state=state)  # type: ignore[arg-type]


def train(run: SeedRun, data: list) -> None:
    """What the loop does with each batch: its episodes, then its row at the frames so far."""
    for batch in data:
        for ep in run.episode_tracker.process(batch):
            run.record_episode(ep)
        run.batches += 1
        run.frames += B * T
        run.add_batch_row({"time/wall_s": float(run.batches)})
        run.flush_metrics()


def steps(client: MlflowClient, run_id: str, key: str) -> list[tuple[int, float]]:
    return sorted((m.step, m.value) for m in client.get_metric_history(run_id, key))


def test_episodes_are_logged_at_the_frame_they_ended_and_read_back_by_episode(
    tmp_path: Path, empty_db: Path
) -> None:
    shutil.copy(empty_db, tmp_path / "mlflow.db")
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    data = batches(3)
    run = seed_run(uri, tmp_path / "new")
    train(run, data)
    client = MlflowClient(uri)
    rid = run.tracker.run_id
    # The frames each episode ended at, from the batches' done flags: by step, then env.
    ends = [
        16 * k + t * B + b + 1
        for k, batch in enumerate(data)
        for t in range(T)
        for b in range(B)
        if batch["next", "done"][b, t, 0]
    ]
    lengths = steps(client, rid, "episode.length")
    assert [s for s, _ in lengths] == ends and len(ends) == run.episodes >= 8
    assert [v for _, v in lengths] == run.history["episode/length"]
    # The episode count beside every episode's and batch's row: episodes finished by that frame.
    counts = dict(steps(client, rid, "progress.episodes"))
    assert [counts[e] for e in ends] == list(range(1, len(ends) + 1))
    assert [counts[16 * (k + 1)] for k in range(3)] == [
        sum(1 for e in ends if e <= 16 * (k + 1)) for k in range(3)
    ]
    assert [s for s, _ in steps(client, rid, "time.wall_s")] == [16, 32, 48]  # the same axis
    # The report's per-episode curves, episode by episode.
    curve = metric_series(client, rid, "eval_return.leader_0")
    assert curve.tolist() == run.history["eval_return/leader_0"]
    success = metric_series(client, rid, "episode.success")
    assert success.tolist() == run.history["episode/success"]
    assert metrics_step(run.bookkeeping_state()) == 48 == run.frames


def test_the_old_layout_reads_as_the_same_curves(tmp_path: Path, empty_db: Path) -> None:
    """A store logged before: episodes at their number from 0, batches at frames with the count beside."""
    shutil.copy(empty_db, tmp_path / "mlflow.db")
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    returns, per_batch = [3.5, -1.0, 2.25, 0.5, 7.0], [2, 0, 3]
    t = Tracker(uri, "exp", "old", asynchronous=False)
    rows, e = [], 0
    for k, n in enumerate(per_batch):
        for _ in range(n):
            rows.append((e, {"eval_return/leader_0": returns[e]}))
            e += 1
        rows.append((16 * (k + 1), {"progress/episodes": float(e), "time/wall_s": float(k)}))
    t.log_metrics(rows)
    client = MlflowClient(uri)
    assert metric_series(client, t.run_id, "eval_return.leader_0").tolist() == returns
    # A batch metric by the episodes finished at its batch, as the report reads the discriminator's.
    at = {s: int(v) for s, v in steps(client, t.run_id, "progress.episodes")}
    wall = metric_series(client, t.run_id, "time.wall_s", at)
    assert np.array_equal(wall, [np.nan, np.nan, 1.0, np.nan, np.nan, 2.0], equal_nan=True)


def test_a_run_started_on_the_episode_axis_stays_on_it_when_resumed(tmp_path: Path, empty_db: Path) -> None:
    shutil.copy(empty_db, tmp_path / "mlflow.db")
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    data = batches(2)
    first = seed_run(uri, tmp_path / "old")
    assert first.metrics_step == FRAMES
    state = first.bookkeeping_state() | {"env_generator": first.generator.get_state()}
    del state["metrics_step"]  # a checkpoint from before: its run logs episodes at their number
    assert metrics_step(state | {"counters": {"episodes": 5, "frames": 80}}) == 5
    run = seed_run(uri, tmp_path / "old", state=state)
    assert run.metrics_step == EPISODES
    train(run, data)
    lengths = steps(MlflowClient(uri), run.tracker.run_id, "episode.length")
    assert [s for s, _ in lengths] == list(range(run.episodes))
