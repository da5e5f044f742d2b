"""What one training seed owns besides its slice of the networks: config, run directory, demonstrations,
episode bookkeeping, offer desk and judge, MLflow run and checkpoint.

A seed batch (:class:`~magaisil.training.loop.TrainingLoop` with S seeds) keeps one :class:`SeedRun` per
seed, and each writes exactly what a solo run of its seed writes: its ``config.yaml`` (with its own seed),
its MLflow run (same params, same metrics), its checkpoint. :func:`magaisil.rundir.seed_configs` derives
the per-seed configs of a batch (in :mod:`magaisil.rundir`, which Hydra's callback imports cheaply);
:func:`magaisil.training.build.build_job` builds each :class:`SeedRun` complete (its tracker, episode
tracker, desk and judge, the checkpoint it resumes from).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf

from magaisil.algorithms import SeedSlot
from magaisil.data.demos import DemoStore
from magaisil.data.episode import Episode
from magaisil.data.rollout import EpisodeTracker
from magaisil.envs.core import END_REASONS
from magaisil.judges import OfferDesk
from magaisil.rundir import CLAIM
from magaisil.training.checkpoint import CHECKPOINT_NAME, save_checkpoint
from magaisil.training.tracking import (
    BUDGET,
    EPISODES_AT,
    StateSeries,
    Tracker,
    flatten,
    software_environment,
)

BATCH_MARKER = "time/wall_s"  # a metric every batch logs exactly once
# How a checkpoint's run logs its episodes' metrics (the checkpoint's "metrics_step"): at the frame each
# episode ended, like every other metric; runs started before that log them at their episode number, and
# keep doing so when resumed (one run, one axis).
FRAMES, EPISODES = "frames", "episodes"


def metrics_step(state: dict[str, Any]) -> int:
    """The step a point about checkpoint ``state`` (its evaluation) is logged at: its frames, or its
    episodes for a run that logs episodes at their number."""
    return int(state["counters"]["frames" if state.get("metrics_step") == FRAMES else "episodes"])


class SeedRun:
    """Per-seed state of a training job (everything but the networks, which are stacked in the algorithm)."""

    def __init__(
        self,
        slot: SeedSlot,
        agents: list[str],
        tracker: Tracker,
        episode_tracker: EpisodeTracker,
        generator: torch.Generator,
        env_start: torch.Tensor,
        reference: Episode | None = None,
        desk: OfferDesk | None = None,
        state: dict[str, Any] | None = None,
    ) -> None:
        """``slot``: the seed's part of the algorithm (config, store, streams, pool); ``tracker``: its MLflow
        run; ``generator``: its env stream, ``env_start`` that stream's state before the first reset;
        ``reference``: the shipped demonstration episode the plots compare against; ``desk``: its offer
        desk (an algorithm that uses a judge); ``state``: the checkpoint it resumes from (the algorithm's
        slice excepted)."""
        self.slot, self.cfg, self.index, self.seed = slot, slot.cfg, slot.index, slot.seed
        self.run_dir = Path(self.cfg.run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.agents, self.reference = agents, reference
        self.tracker, self.generator = tracker, generator
        self.episode_tracker = episode_tracker
        # A fresh run logs its episodes at frames; a resumed one on the axis it started on.
        self.metrics_step = FRAMES if state is None else state.get("metrics_step", EPISODES)
        self.desk = desk
        self.judge: Any = desk.judge if desk is not None else None
        self.batches = self.episodes = self.frames = 0
        self.wall_time = 0.0
        self.history: dict[str, list[float]] = {f"eval_return/{a}": [] for a in agents}
        self.history |= {"episode/length": [], "episode/success": []}
        self.end_reasons: dict[str, int] = {r: 0 for r in END_REASONS[1:]}
        self.recent_lengths: list[int] = []
        # Metric rows not yet in MLflow: (step, metrics, episode that wrote it, batch that wrote it); one of
        # the two is None.
        self.pending_rows: list[tuple[int, dict[str, float], int | None, int | None]] = []
        self.state_series = StateSeries()  # the rows' run-state metrics, written where they change
        self.training = True  # false once the seed reached its budget (its final checkpoint is written)
        self.status: str | None = None  # FINISHED once closed; else the job's status when it ends
        self.env_generator = (
            env_start  # its env stream's state when it last stopped drawing from the live one
        )
        store = self.store
        self.initial_demo_returns = {g: store.mean_episode_return(g) for g in store.groups}
        self.demo_length = float(store.size("leader")) / max(1, len(store.episode_returns("leader")))
        if state is not None:
            self.load_bookkeeping(state)
        # What a crash between the metrics write and the checkpoint left in MLflow: the last episode (one
        # episode/length point each) and the number of batches logged (one time/wall_s point each),
        # skipped when the resumed run redoes them.
        self.logged_upto = tracker.points("episode/length") - 1
        self.batches_logged = tracker.points(BATCH_MARKER)

    @property
    def store(self) -> DemoStore:
        """The seed's demonstration store (its slot's: the pool swaps into it)."""
        return self.slot.store

    @property
    def budget(self) -> int:
        return int(self.cfg.episodes)

    # --- MLflow: the run's record --------------------------------------------------------------------
    def log_start(self, warmed: dict[str, float]) -> None:
        """A fresh run's first record: params, tags, its ``config.yaml``, the budget and the warm start's
        last losses at frame 0."""
        t = self.tracker
        t.log_params(flatten(OmegaConf.to_container(self.cfg, resolve=True)))
        t.set_tag("run_dir", str(self.run_dir.resolve()))
        t.set_tag("label", self.cfg.label)
        for key, value in software_environment().items():
            t.set_tag(key, value)
        t.log_artifact(self.run_dir / CLAIM)
        t.log_metrics([(0, {BUDGET: float(self.budget), **warmed})])

    def log_extension(self, saved_budget: int) -> None:
        """A resume to a new budget (``episodes=N``) adds it to ``budget.episodes`` at the frames trained so
        far (params are immutable: ``params.episodes`` keeps the first budget); once, however often the
        extended run is resumed before its next checkpoint. A run from before the series gets its first
        budget at frame 0 as well."""
        if self.budget == saved_budget:
            return
        logged = self.tracker.history(BUDGET)
        if logged and logged[-1][1] == self.budget:
            return
        first = [] if logged else [(0, {BUDGET: float(saved_budget)})]
        self.tracker.log_metrics([*first, (self.frames, {BUDGET: float(self.budget)})])

    def episodes_worth(self, frames: int) -> float:
        """Episodes' worth of ``frames`` at this seed's recent mean episode length (the demonstrations'
        length before any episode finished)."""
        mean_len = float(np.mean(self.recent_lengths[-100:])) if self.recent_lengths else self.demo_length
        return frames / mean_len

    def record_episode(self, ep: Episode) -> None:
        """Queue a finished episode's metrics at the frame it ended (the seed's frames before this batch
        plus its frame in the batch), with the episodes finished by then (``progress/episodes``)."""
        row: dict[str, float] = {}
        for name, traj in ep.agents.items():
            row[f"eval_return/{name}"] = traj.eval_return
            self.history[f"eval_return/{name}"].append(traj.eval_return)
        row["episode/length"] = float(ep.length)
        row["episode/success"] = float(ep.success)
        self.history["episode/length"].append(float(ep.length))
        self.history["episode/success"].append(float(ep.success))
        self.end_reasons[ep.end_reason] += 1
        # How episodes end, by name: each reason's count so far (a step function, written where it moves;
        # the counts' steps say exactly which episode ended how, see magaisil.report.runs).
        row |= {f"end/{r}": float(n) for r, n in self.end_reasons.items()}
        self.recent_lengths.append(ep.length)
        at = ep.episode
        if self.metrics_step == FRAMES:
            row[EPISODES_AT] = float(ep.episode + 1)
            at = self.frames + self.episode_tracker.end_frame(ep)
        for step, part in self.state_series.thin(at, row):
            self.pending_rows.append((step, part, ep.episode, None))
        self.episodes += 1

    def add_batch_row(self, metrics: dict[str, float]) -> None:
        """Queue this batch's metrics at the seed's frames so far (a step every batch advances) with the
        episode count beside them, its unchanged run-state metrics left out."""
        metrics[EPISODES_AT] = float(self.episodes)
        for step, row in self.state_series.thin(self.frames, metrics):
            self.pending_rows.append((step, row, None, self.batches))

    def close_series(self) -> None:
        """Queue the last held value of each run-state metric: the run has ended. The rows count as one
        batch past the last (every batch's rows are logged by then); a crash between their write and the
        closing checkpoint writes them twice, the same values at the same steps."""
        for step, row in self.state_series.close():
            self.pending_rows.append((step, row, None, self.batches + 1))

    def flush_metrics(self) -> None:
        """Write the pending rows to MLflow, skipping those a crash left logged already: an episode's rows
        (including a state value it ends at an earlier step) by the episode, a batch's by the batch."""
        rows = [
            (s, m)
            for s, m, episode, batch in self.pending_rows
            if (episode > self.logged_upto if batch is None else batch > self.batches_logged)
        ]
        self.tracker.log_metrics(rows)
        self.pending_rows = []

    def counters(self) -> dict[str, Any]:
        return {
            "batches": self.batches,
            "episodes": self.episodes,
            "frames": self.frames,
            "wall_time": self.wall_time,
        }

    def bookkeeping_state(self) -> dict[str, Any]:
        """The part of the checkpoint that is this module's."""
        return {
            "config": OmegaConf.to_container(self.cfg, resolve=True),
            "desk": self.desk.state_dict() if self.desk is not None else None,
            "store": self.store.state_dict(),
            "counters": self.counters(),
            "history": self.history,
            "initial_demo_returns": self.initial_demo_returns,
            "end_reasons": self.end_reasons,
            "recent_lengths": self.recent_lengths[-100:],
            "mlflow_run_id": self.tracker.run_id,
            "state_series": self.state_series.held,
            "metrics_step": self.metrics_step,
        }

    def load_bookkeeping(self, state: dict[str, Any]) -> None:
        self.store.load_state_dict(state["store"])
        c = state["counters"]
        self.batches, self.episodes, self.frames, self.wall_time = (
            c["batches"],
            c["episodes"],
            c["frames"],
            c["wall_time"],
        )
        self.history, self.end_reasons = state["history"], state["end_reasons"]
        self.initial_demo_returns = state["initial_demo_returns"]
        self.recent_lengths = list(state["recent_lengths"])
        # A checkpoint from before the state series starts it empty: its first batch writes every value.
        self.state_series.held = {k: list(v) for k, v in state.get("state_series", {}).items()}
        if self.desk is not None:
            self.desk.load_state_dict(state["desk"])
            self.desk.resume()
        self.episode_tracker.finished = self.episodes
        self.generator.set_state(state["env_generator"])
        self.env_generator = state["env_generator"]

    # --- checkpoint and end --------------------------------------------------------------------------
    def checkpoint(self, algorithm: Any, closed: bool = False) -> Path:
        """The seed's checkpoint, with ``algorithm``'s slice of this seed. Its env stream is the live one
        while it trains; the one it had when it stopped training (or, before its first batch, before the
        first reset) otherwise."""
        self.flush_metrics()
        live = self.training and self.batches > 0
        state = self.bookkeeping_state() | {
            "algorithm": algorithm.seed_state_dict(self.index),
            "env_generator": self.generator.get_state() if live else self.env_generator,
            "closed": closed,
        }
        path = save_checkpoint(self.run_dir / CHECKPOINT_NAME, state)
        self.logged_upto = max(self.logged_upto, self.episodes - 1)
        self.batches_logged = max(self.batches_logged, self.batches)
        return path

    def stop_training(self, algorithm: Any) -> None:
        """The seed reached its budget (its final checkpoint is written): freeze its slice of ``algorithm``
        and keep its env stream as it is now."""
        self.training = False
        self.env_generator = self.generator.get_state()
        algorithm.freeze(self.index)

    def close(self, algorithm: Any) -> None:
        """A finished run's last steps once its final plots are logged: the run-state series' ends, the MLflow
        run's end, and a checkpoint that records them (a resume of it changes nothing)."""
        self.close_series()
        self.flush_metrics()
        self.tracker.end("FINISHED")
        self.status = "FINISHED"
        self.checkpoint(algorithm, closed=True)

    def end(self, status: str) -> None:
        """The job ends (``status``: how): the judge closes, and a run not closed ends its MLflow run."""
        if self.judge is not None:
            self.judge.close()
        if self.status is None:  # not closed: stopped, crashed or failed
            self.status = status
            self.tracker.end("KILLED" if status == "INTERRUPTED" else status)

    def summary(self, status: str) -> dict[str, Any]:
        last = {k: float(np.mean(v[-50:])) if v else float("nan") for k, v in self.history.items()}
        return {
            "status": status,
            "seed": self.seed,
            "episodes": self.episodes,
            "batches": self.batches,
            "frames": self.frames,
            "wall_time_s": self.wall_time,
            "run_dir": str(self.run_dir),
            "mlflow_run_id": self.tracker.run_id,
            "tracking_uri": self.tracker.tracking_uri,
            "last50": last,
            "initial_demo_returns": self.initial_demo_returns,
            "demo_returns": {g: self.store.mean_episode_return(g) for g in self.store.groups},
        }
