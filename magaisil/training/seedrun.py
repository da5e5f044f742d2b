"""What one training seed owns besides its slice of the networks: config, run directory, demonstrations,
episode bookkeeping, offer desk and judge, MLflow run and checkpoint.

A seed batch (:class:`~magaisil.training.loop.TrainingLoop` with S seeds) keeps one :class:`SeedRun` per
seed, and each writes exactly what a solo run of its seed writes: its ``config.yaml`` (with its own seed),
its MLflow run (same params, same metrics), its checkpoint. :func:`magaisil.rundir.seed_configs` derives
the per-seed configs of a batch (in :mod:`magaisil.rundir`, which Hydra's callback imports cheaply).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from magaisil.algorithms import SeedSlot
from magaisil.data.demos import DemoStore
from magaisil.data.episode import Episode
from magaisil.envs.core import END_REASONS
from magaisil.judges import OfferDesk, make_judge, score_for, split_trainer_config
from magaisil.training.tracking import EPISODES_AT, StateSeries, Tracker


class SeedRun:
    """Per-seed state of a training job (everything but the networks, which are stacked in the algorithm)."""

    def __init__(self, slot: SeedSlot, agents: list[str], reference: Episode | None = None) -> None:
        """``slot``: the seed's part of the algorithm (config, store, streams, pool); ``reference``: the
        shipped demonstration episode the plots compare against."""
        self.slot, self.cfg, self.index, self.seed = slot, slot.cfg, slot.index, slot.seed
        self.run_dir = Path(self.cfg.run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.agents, self.reference = agents, reference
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
        self.env_generator = None  # the seed's env stream when it last stopped drawing from the live one
        self.desk: OfferDesk | None = None
        self.judge: Any = None
        self.tracker: Tracker | None = None
        self.logged_upto, self.batches_logged = -1, 0
        store = self.store
        self.initial_demo_returns = {g: store.mean_episode_return(g) for g in store.groups}
        self.demo_length = float(store.size("leader")) / max(1, len(store.episode_returns("leader")))

    @property
    def store(self) -> DemoStore:
        """The seed's demonstration store (its slot's: the pool swaps into it)."""
        return self.slot.store

    @property
    def budget(self) -> int:
        return int(self.cfg.episodes)

    def open_desk(self, algorithm: Any, plot: Callable[[Episode], Path]) -> None:
        """The seed's judge and offer desk (an algorithm that uses a judge): its decision log in its run
        directory, its seed, and the score of its own slice of ``algorithm`` (issue 15: what is asked)."""
        trainer_cfg = OmegaConf.to_container(self.cfg.trainer, resolve=True)
        trainer_cfg["decision_log"] = str(self.run_dir / "decisions.jsonl")
        if "seed" in trainer_cfg:
            trainer_cfg["seed"] = self.seed
        policy, trainer_cfg = split_trainer_config(trainer_cfg)
        score = score_for(policy, algorithm, self.slot)  # one line for an algorithm without D
        self.judge = make_judge(**trainer_cfg)
        self.desk = OfferDesk(
            self.judge,
            self.store,
            plot=plot,
            policy=policy,
            score=score,
            run_episodes=self.budget,
            seed=self.seed,
        )

    def episodes_worth(self, frames: int) -> float:
        """Episodes' worth of ``frames`` at this seed's recent mean episode length (the demonstrations'
        length before any episode finished)."""
        mean_len = float(np.mean(self.recent_lengths[-100:])) if self.recent_lengths else self.demo_length
        return frames / mean_len

    def record_episode(self, ep: Episode) -> None:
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
        for step, part in self.state_series.thin(ep.episode, row):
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
