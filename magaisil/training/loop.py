"""The training loop, top to bottom. One iteration:

collector batch -> reward-model update (discriminator vs demo store) -> relabel rewards -> GAE + PPO
epochs -> finished episodes -> offer desk and judge (for an algorithm that ``uses_judge``) -> the
algorithm's episode hook (pool, swap, top-K...) -> MLflow.

A job trains S seeds of one configuration at once (``seeds=[...]``; a solo run is S = 1): one batched env
of S x ``num_envs`` environments, seed-major, one algorithm whose networks are stacked per seed, and one
:class:`~magaisil.training.seedrun.SeedRun` per seed for everything else (store, desk, judge, counters,
run directory, MLflow run, checkpoint), all built by :func:`~magaisil.training.build.build_job` before
the loop starts. No quantity is reduced across seeds. A seed that reaches its budget writes its final
checkpoint, is frozen (:meth:`Algorithm.freeze`) and stops being recorded.

The loop knows algorithms and judges only by the capabilities they declare, never by class.

Checkpoints are taken at batch boundaries; right after each periodic one, the environments are reset, so a
resumed run (which starts from freshly reset environments) continues exactly as the uninterrupted one would.
Metrics reach MLflow just before each checkpoint, and a resumed run skips the episodes and batches already
logged (a crash may fall between that write and the checkpoint), so it neither loses nor duplicates a point.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from omegaconf import DictConfig
from tqdm import tqdm

from magaisil.data.episode import Episode
from magaisil.envs.core import group_of
from magaisil.plotting.worker import draw_episode_panel
from magaisil.training import interrupt
from magaisil.training.build import Job, build_job
from magaisil.training.checkpoint import CHECKPOINT_NAME
from magaisil.training.seedrun import BATCH_MARKER, SeedRun


class Laps:
    """Durations of a batch's phases, each from the end of the one before."""

    def __init__(self) -> None:
        self.times: dict[str, float] = {}
        self.last = time.perf_counter()

    def lap(self, phase: str) -> None:
        now = time.perf_counter()
        self.times[f"time/{phase}_s"] = now - self.last
        self.last = now


class TrainingLoop:
    """Trains every seed of a built :class:`~magaisil.training.build.Job` to its budget (:meth:`run`).

    ``job``: the built job, or its per-seed configs (built here: :func:`~magaisil.training.build.build_job`).
    """

    def __init__(self, job: Job | Sequence[DictConfig]) -> None:
        if not isinstance(job, Job):
            job = build_job(list(job))
        self.cfg = job.cfgs[0]  # the loop's settings (checkpoint_every, plot_every...): one job config
        self.task, self.env, self.algorithm = job.task, job.env, job.algorithm
        self.collector, self.runs, self.plots = job.collector, job.runs, job.plots
        self.agents = job.agents

    # --- the loop ------------------------------------------------------------------------------------
    def run(self) -> list[dict[str, Any]]:
        """Collect a batch, update the reward model, relabel, update the policy, take the finished
        episodes to the desk and the algorithm (:meth:`_iteration`); log; freeze and close the seeds at
        their budget; checkpoint (periodically and on a stop). Returns one summary per seed."""
        bar = self._bar()
        status = "FINISHED"
        t_batch = time.perf_counter()
        try:
            for run in self.runs:
                if not run.training and run.status is None:  # a finished run stopped before its closing
                    self._close(run)
            for batch in self.collector if self._training() else ():
                collect_s = time.perf_counter() - t_batch
                per_seed = self._iteration(batch)
                self._log_batch(batch.numel(), per_seed, collect_s, time.perf_counter() - t_batch)
                bar.update(sum(min(r.episodes, r.budget) for r in self.runs) - bar.n)
                bar.set_postfix(self._postfix(per_seed), refresh=False)
                periodic = any(r.training and r.batches % self.cfg.checkpoint_every == 0 for r in self.runs)
                stop = interrupt.requested() is not None  # Ctrl-C / SIGTERM: stop here, with a checkpoint
                self._close_budgets()
                if not self._training():
                    break
                if periodic or stop:
                    self._checkpoint_and_reset()
                if stop:
                    status = "INTERRUPTED"
                    break
                if (
                    self.cfg.stop_after_batches
                    and max(r.batches for r in self.runs) >= self.cfg.stop_after_batches
                ):
                    status = "KILLED"  # a simulated crash: nothing after the last checkpoint is kept
                    break
                t_batch = time.perf_counter()
        except BaseException:
            status = "FAILED"
            raise
        finally:
            bar.close()
            self.collector.shutdown()
            for run in self.runs:
                run.end(status)
            self.plots.close()  # the periodic figures still being drawn
        return [run.summary(run.status) for run in self.runs]

    def _training(self) -> bool:
        return any(r.training for r in self.runs)

    def _bar(self) -> tqdm:
        cfg, s = self.cfg, len(self.runs)
        return tqdm(
            total=sum(r.budget for r in self.runs),
            initial=sum(min(r.episodes, r.budget) for r in self.runs),
            unit="ep",
            disable=not cfg.progress,
            desc=f"{cfg.algo.name}-{cfg.demos.name} " + (f"s{self.runs[0].seed}" if s == 1 else f"{s} seeds"),
            dynamic_ncols=True,
        )

    def _log_batch(
        self, numel: int, per_seed: list[dict[str, float]], collect_s: float, elapsed: float
    ) -> None:
        """Each training seed's batch row (its counters advanced) and the judge's progress report."""
        frames = numel // len(self.runs)
        for run, metrics in zip(self.runs, per_seed):
            if not run.training:
                continue
            metrics["time/env_steps_per_s"] = numel / max(collect_s, 1e-9)
            metrics["time/collect_s"] = collect_s
            run.batches += 1
            run.frames += frames
            run.wall_time += elapsed
            metrics[BATCH_MARKER] = run.wall_time
            run.add_batch_row(metrics)
            if run.judge is not None:
                run.judge.report_progress(self._progress_status(run, metrics))

    def _close_budgets(self) -> None:
        """The seeds at their budget: their final checkpoint, frozen, closed."""
        for run in self.runs:
            if run.training and run.episodes >= run.budget:
                run.checkpoint(self.algorithm)
                run.stop_training(self.algorithm)
                self._close(run)

    def _checkpoint_and_reset(self) -> None:
        """Every training seed's checkpoint, then fresh environments: a resumed run starts from them too."""
        for run in self.runs:
            if run.training:
                run.checkpoint(self.algorithm)
        self.collector.reset()
        for run in self.runs:
            run.episode_tracker.reset()

    def _iteration(self, batch) -> list[dict[str, float]]:
        """One batch's learning, per seed: the reward model, the relabelled rewards, the policy; then the
        finished episodes, to the desk and the algorithm; then the periodic figures. Each phase's duration
        goes to MLflow as ``time/<phase>_s`` (the benchmarks read them)."""
        algo, s = self.algorithm, len(self.runs)
        worth = [run.episodes_worth(batch.numel() // s) for run in self.runs]
        laps = Laps()
        metrics = algo.update_reward_model(batch, worth)
        laps.lap("discriminator")
        algo.relabel(batch)
        laps.lap("relabel")
        for m, ppo in zip(metrics, algo.update_policy(batch, worth)):
            m |= ppo
        laps.lap("ppo")
        finished = self._episodes(batch)
        laps.lap("episodes")
        self._judge(finished, metrics)
        laps.lap("judge_pool")
        self._plot(finished)
        laps.lap("plots")
        for m in metrics:
            m |= laps.times
        return metrics

    def _episodes(self, batch) -> list[list[Episode]]:
        """Each training seed's finished episodes in ``batch``, numbered from its own counter."""
        b, finished = self.cfg.num_envs, []
        for run in self.runs:
            eps = []
            if run.training:
                eps = run.episode_tracker.process(batch[run.index * b : (run.index + 1) * b])
            for ep in eps:
                run.record_episode(ep)
            finished.append(eps)
        return finished

    def _judge(self, finished: list[list[Episode]], metrics: list[dict[str, float]]) -> None:
        """The episodes to the seed's desk (its judge's decisions to its pool), then to the algorithm."""
        for run, eps, m in zip(self.runs, finished, metrics):
            if not run.training:
                continue
            if run.desk is not None:
                m |= run.desk.exchange(eps, run.slot.pool.accept)
            m |= self.algorithm.on_episodes(eps, run.slot)
            if run.desk is not None:
                m |= run.desk.metrics()

    def _plot(self, finished: list[list[Episode]]) -> None:
        """Every ``plot_every`` episodes a seed's latest one, drawn by the plot worker."""
        every = self.cfg.plot_every
        for run, eps in zip(self.runs, finished):
            if eps and every and (run.episodes - len(eps)) // every != run.episodes // every:
                path = run.run_dir / "plots" / f"episode_{eps[-1].episode:06d}.png"
                reference = run.slot.pool.reference_episode(run.reference)
                self.plots.submit(
                    draw_episode_panel, path, self.task, eps[-1], reference=reference, dpi=self.cfg.plot_dpi
                )

    def _progress_status(self, run: SeedRun, metrics: dict[str, float]) -> dict[str, Any]:
        return {
            "episodes": run.episodes,
            "budget": run.budget,
            **run.slot.pool.status(),  # capacity, fill, swaps
            "accepted": metrics.get("judge/accepted", 0.0),
            "judging": run.desk.counts() if run.desk is not None else {},  # pacing
            "demo_returns": {g: run.store.mean_episode_return(g) for g in self.env.group_map},
            "learning_curve": {a: run.history[f"eval_return/{a}"] for a in self.agents},
        }

    def _postfix(self, per_seed: list[dict[str, float]]) -> dict[str, str]:
        """Recent returns and success (means over the seeds still training), pool and speed."""
        window = 20
        live = [(r, m) for r, m in zip(self.runs, per_seed) if r.training] or list(zip(self.runs, per_seed))

        def recent(key: str) -> float | None:
            values = [np.mean(r.history[key][-window:]) for r, _ in live if r.history[key]]
            return float(np.mean(values)) if values else None

        out = {}
        for a in self.agents[:2]:
            v = recent(f"eval_return/{a}")
            if v is not None:
                out[group_of(a)[0].upper()] = f"{v:.0f}"
        success = recent("episode/success")
        if success is not None:
            out["succ"] = f"{success:.2f}"
        out |= live[0][0].slot.pool.postfix()
        metrics = live[0][1]
        if len(self.runs) == 1 and self.runs[0].desk is not None:
            out |= self.runs[0].desk.postfix()  # answered / pending / dropped / timed out
        if len(self.runs) > 1:
            out["done"] = f"{sum(not r.training for r in self.runs)}/{len(self.runs)}"
        out["sps"] = f"{metrics.get('time/env_steps_per_s', 0):.0f}"
        return out

    # --- closing -------------------------------------------------------------------------------------
    def _finish(self, run: SeedRun) -> None:
        """A finished run's learning curves, and its plots and checkpoint as MLflow artifacts."""
        from magaisil.plotting import plot_learning_curves, save_figure

        plots = run.run_dir / "plots"
        for agent in self.agents:
            group = group_of(agent)
            levels = {
                f"{self.cfg.demos.name} demos": run.initial_demo_returns[group],
                "final demo store": run.store.mean_episode_return(group),
            }
            curve = np.asarray(run.history[f"eval_return/{agent}"])[None]
            fig = plot_learning_curves(
                {self.cfg.algo.name: curve},
                agent_label=agent,
                levels=levels,
                smooth=10,
                swaps=run.slot.pool.swap_episodes(group),
            )
            save_figure(fig, plots / f"learning_curve_{agent}.png")
        self.plots.wait()  # the periodic figures, before they are logged
        for p in sorted(plots.glob("*.png")):
            run.tracker.log_artifact(p, "plots")
        run.tracker.log_artifact(run.run_dir / CHECKPOINT_NAME, "checkpoint")

    def _close(self, run: SeedRun) -> None:
        """A finished run's closing steps: final plots and artifacts, then the run's own closing."""
        self._finish(run)
        run.close(self.algorithm)
