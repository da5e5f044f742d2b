"""The training loop, top to bottom. One iteration:

collector batch -> reward-model update (discriminator vs demo store) -> relabel rewards -> GAE + PPO
epochs -> finished episodes -> offer desk and judge (for an algorithm that ``uses_judge``) -> the
algorithm's episode hook (pool, swap, top-K...) -> MLflow.

A job trains S seeds of one configuration at once (``seeds=[...]``; a solo run is S = 1): one batched env
of S x ``num_envs`` environments, seed-major, one algorithm whose networks are stacked per seed, and one
:class:`~magaisil.training.seedrun.SeedRun` per seed for everything else (store, desk, judge, counters,
run directory, MLflow run, checkpoint). No quantity is reduced across seeds. A seed that reaches its budget
writes its final checkpoint, is frozen (:meth:`Algorithm.freeze`) and stops being recorded.

The loop knows algorithms and judges only by the capabilities they declare, never by class.

Checkpoints are taken at batch boundaries; right after each periodic one, the environments are reset, so a
resumed run (which starts from freshly reset environments) continues exactly as the uninterrupted one would.
Metrics reach MLflow just before each checkpoint, and a resumed run skips the episodes and batches already
logged (a crash may fall between that write and the checkpoint), so it neither loses nor duplicates a point.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.collectors import Collector
from tqdm import tqdm

from magaisil.algorithms import algorithm_class
from magaisil.config import validate_train
from magaisil.data.demos import DemoStore, demo_dynamics, demo_paths
from magaisil.data.episode import Episode, load_episodes
from magaisil.data.rollout import EpisodeTracker
from magaisil.envs.config import env_config
from magaisil.envs.core import FOLLOWER_OBS, LEADER_OBS, group_of
from magaisil.envs.geometry import task_from_dict
from magaisil.envs.torchrl_env import FormationEnv
from magaisil.plotting.worker import PlotWorker, draw_episode_panel
from magaisil.training import interrupt
from magaisil.training.checkpoint import CHECKPOINT_NAME, load_checkpoint, save_checkpoint
from magaisil.training.seedrun import SeedRun
from magaisil.training.tracking import BUDGET, Tracker, default_run_name, flatten, software_environment

BATCH_MARKER = "time/wall_s"  # a metric every batch logs exactly once
SHARED_KEYS = ("task", "env", "algo", "demos", "trainer", "model", "episodes", "num_envs", "rollout_steps")


class TrainingLoop:
    """Builds everything a job needs from its config, then :meth:`run` trains every seed to its budget.

    ``cfgs``: one config per seed (:func:`magaisil.rundir.seed_configs` of a job's; a resumed batch's each
    from its own checkpoint, ``resume`` set to its run directory). A solo run is a list of one.
    """

    def __init__(self, cfgs: list[DictConfig]) -> None:
        for c in cfgs:
            validate_train(OmegaConf.to_object(c))  # type: ignore[arg-type]
        first = cfgs[0]
        shared = {key: OmegaConf.to_container(first, resolve=True)[key] for key in SHARED_KEYS}
        for c in cfgs[1:]:
            plain = OmegaConf.to_container(c, resolve=True)
            for key in SHARED_KEYS:
                if plain[key] != shared[key]:
                    raise ValueError(f"the seeds of a batch must share {key!r}; seed {c.seed} differs")
        self.cfg, self.cfgs = first, cfgs
        self.seeds = [int(c.seed) for c in cfgs]
        s = len(cfgs)
        torch.set_num_threads(first.torch_threads)
        self.device = torch.device(first.device)
        # The periodic figures, drawn off the training thread (issue 25). Started at the first figure, not
        # here: a short run (most of the test suite) then never pays for the child's matplotlib imports.
        self.plots = PlotWorker()

        self.task = task_from_dict(
            OmegaConf.to_container(first.task, resolve=True), f"task {first.task.name}"
        )
        self.env = FormationEnv(
            self.task,
            env_config(OmegaConf.to_container(first.env, resolve=True)),
            num_envs=first.num_envs * s,
            device=self.device,
        )
        self.env.core.seed(self.seeds)
        self.agents = [a for names in self.env.group_map.values() for a in names]
        demos_dyn = demo_dynamics(self.env.cfg.dynamics.model, first.demos.get("dynamics"))  # issue 17
        store_path, ref_path = demo_paths(self.task.name, first.demos.name, first.demos.path, demos_dyn)
        obs_dims = {"leader": LEADER_OBS, "follower": FOLLOWER_OBS}
        expect = {
            "task": self.task.name,
            "obs_dims": obs_dims,
            "n_actions": self.env.n_actions,
            "dynamics": demos_dyn,
        }
        reference = load_episodes(ref_path)[0] if ref_path.exists() else None
        # Each seed its own store: its pool swaps only its demonstrations.
        stores = [DemoStore.load(store_path, expect=expect, device="cpu") for _ in cfgs]
        self.algorithm = algorithm_class(first.algo.name)(cfgs, self.env, stores, self.device)
        self.runs = [SeedRun(slot, self.agents, reference) for slot in self.algorithm.slots]
        if self.algorithm.uses_judge:
            for run in self.runs:
                run.open_desk(self.algorithm, plot=lambda ep, r=run: self._plot_offer(r, ep))

        for run in self.runs:  # the first reset draws from it: a start checkpoint keeps it
            run.env_generator = self.env.core.generators[run.index].get_state()
        self.collector = Collector(
            self.env,
            self.algorithm.policy,
            frames_per_batch=first.num_envs * s * first.rollout_steps,
            total_frames=-1,
            device=self.device,
            auto_register_policy_transforms=False,
        )
        for run in self.runs:
            run.episode_tracker = EpisodeTracker(
                self.task.name, self.env.group_map, first.num_envs, self.env.cfg.sonar.sectors
            )

        warm = self.algorithm.warm_start() if not any(c.resume for c in cfgs) else [{}] * s
        for run, warmed in zip(self.runs, warm):
            state = (
                load_checkpoint(Path(run.cfg.resume) / CHECKPOINT_NAME, self.device)
                if run.cfg.resume
                else None
            )
            c = run.cfg
            run.tracker = Tracker(
                c.mlflow.tracking_uri,
                c.mlflow.experiment or self.task.name,
                c.mlflow.run_name or default_run_name(run.run_dir),
                run_id=state["mlflow_run_id"] if state else None,
            )
            if state:
                self._load(run, state)
                self._log_extension(run, int(state["config"]["episodes"]))
            else:
                run.tracker.log_params(flatten(OmegaConf.to_container(c, resolve=True)))
                run.tracker.set_tag("run_dir", str(run.run_dir.resolve()))
                run.tracker.set_tag("label", c.label)
                for key, value in software_environment().items():
                    run.tracker.set_tag(key, value)
                (run.run_dir / "config.yaml").write_text(OmegaConf.to_yaml(c, resolve=True))
                run.tracker.log_artifact(run.run_dir / "config.yaml")
                run.tracker.log_metrics([(0, {BUDGET: float(run.budget), **warmed})])  # frame 0
            # What a crash between the metrics write and the checkpoint left in MLflow: the last episode and
            # the number of batches logged (one time/wall_s point each), skipped when the resumed run redoes.
            run.logged_upto = run.tracker.last_step("episode/length")
            run.batches_logged = run.tracker.points(BATCH_MARKER)
            if run.episodes >= run.budget:  # resumed from its final checkpoint: only its closing is left
                run.training = False
                self.algorithm.freeze(run.index)
            elif state is None:  # a checkpoint from the start: however early the run stops, it resumes
                self.checkpoint(run)
        if any(c.resume for c in cfgs):
            self.collector.reset()

    # --- the loop ------------------------------------------------------------------------------------
    def run(self) -> list[dict[str, Any]]:
        cfg, s = self.cfg, len(self.runs)
        solo = self.runs[0]
        bar = tqdm(
            total=sum(r.budget for r in self.runs),
            initial=sum(min(r.episodes, r.budget) for r in self.runs),
            unit="ep",
            disable=not cfg.progress,
            desc=f"{cfg.algo.name}-{cfg.demos.name} " + (f"s{solo.seed}" if s == 1 else f"{s} seeds"),
            dynamic_ncols=True,
        )
        status = "FINISHED"
        t_batch = time.perf_counter()
        try:
            for run in self.runs:
                if not run.training and run.status is None:  # a finished run stopped before its closing
                    self._close(run)
            for batch in self.collector if any(r.training for r in self.runs) else ():
                collect_s = time.perf_counter() - t_batch
                per_seed = self._iteration(batch)
                elapsed = time.perf_counter() - t_batch
                frames = batch.numel() // s
                for run, metrics in zip(self.runs, per_seed):
                    if not run.training:
                        continue
                    metrics["time/env_steps_per_s"] = batch.numel() / max(collect_s, 1e-9)
                    metrics["time/collect_s"] = collect_s
                    run.batches += 1
                    run.frames += frames
                    run.wall_time += elapsed
                    metrics[BATCH_MARKER] = run.wall_time
                    run.add_batch_row(metrics)
                    if run.judge is not None:
                        run.judge.report_progress(self._progress_status(run, metrics))
                bar.update(sum(min(r.episodes, r.budget) for r in self.runs) - bar.n)
                bar.set_postfix(self._postfix(per_seed), refresh=False)
                periodic = any(r.training and r.batches % cfg.checkpoint_every == 0 for r in self.runs)
                stop = interrupt.requested() is not None  # Ctrl-C / SIGTERM: stop here, with a checkpoint
                for run in self.runs:
                    if run.training and run.episodes >= run.budget:  # its final state: freeze and close it
                        self.checkpoint(run)
                        run.training = False
                        run.env_generator = self.env.core.generators[run.index].get_state()
                        self.algorithm.freeze(run.index)
                        self._close(run)
                if not any(r.training for r in self.runs):
                    break
                if periodic or stop:
                    for run in self.runs:
                        if run.training:
                            self.checkpoint(run)
                    self.collector.reset()
                    for run in self.runs:
                        run.episode_tracker.reset()
                if stop:
                    status = "INTERRUPTED"
                    break
                if cfg.stop_after_batches and max(r.batches for r in self.runs) >= cfg.stop_after_batches:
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
                if run.judge is not None:
                    run.judge.close()
                if run.status is None:  # not closed: stopped, crashed or failed
                    run.status = status
                    run.tracker.end("KILLED" if status == "INTERRUPTED" else status)
            self.plots.close()  # the periodic figures still being drawn
        return [run.summary(run.status) for run in self.runs]

    def _iteration(self, batch) -> list[dict[str, float]]:
        algo, s = self.algorithm, len(self.runs)
        b = self.cfg.num_envs
        worth = [run.episodes_worth(batch.numel() // s) for run in self.runs]
        laps = [time.perf_counter()]  # phase durations go to MLflow as time/<phase>_s (benchmarks read them)
        metrics = algo.update_reward_model(batch, worth)
        laps.append(time.perf_counter())
        algo.relabel(batch)
        laps.append(time.perf_counter())
        for m, ppo in zip(metrics, algo.update_policy(batch, worth)):
            m |= ppo
        laps.append(time.perf_counter())
        finished: list[list[Episode]] = []
        for run in self.runs:  # each seed's episodes, numbered from its own counter
            eps = []
            if run.training:
                eps = run.episode_tracker.process(batch[run.index * b : (run.index + 1) * b])
            for ep in eps:
                run.record_episode(ep)
            finished.append(eps)
        laps.append(time.perf_counter())
        for run, eps, m in zip(self.runs, finished, metrics):
            if not run.training:
                continue
            if run.desk is not None:
                m |= run.desk.exchange(eps, run.slot.pool.accept)
            m |= algo.on_episodes(eps, run.slot)
            if run.desk is not None:
                m |= run.desk.metrics()
        laps.append(time.perf_counter())
        every = self.cfg.plot_every
        for run, eps in zip(self.runs, finished):
            if eps and every and (run.episodes - len(eps)) // every != run.episodes // every:
                path = run.run_dir / "plots" / f"episode_{eps[-1].episode:06d}.png"
                reference = run.slot.pool.reference_episode(run.reference)
                self.plots.submit(
                    draw_episode_panel, path, self.task, eps[-1], reference=reference, dpi=self.cfg.plot_dpi
                )
        laps.append(time.perf_counter())
        phases = ("discriminator", "relabel", "ppo", "episodes", "judge_pool", "plots")
        times = {f"time/{p}_s": t1 - t0 for p, t0, t1 in zip(phases, laps[:-1], laps[1:])}
        for m in metrics:
            m |= times
        return metrics

    def _progress_status(self, run: SeedRun, metrics: dict[str, float]) -> dict[str, Any]:
        return {
            "episodes": run.episodes,
            "budget": run.budget,
            **run.slot.pool.status(),  # capacity, fill, swaps
            "accepted": metrics.get("judge/accepted", 0.0),
            "judging": run.desk.counts() if run.desk is not None else {},  # issue 15: pacing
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
            out |= self.runs[0].desk.postfix()  # issue 15: answered / pending / dropped / timed out
        if len(self.runs) > 1:
            out["done"] = f"{sum(not r.training for r in self.runs)}/{len(self.runs)}"
        out["sps"] = f"{metrics.get('time/env_steps_per_s', 0):.0f}"
        return out

    # --- plots ---------------------------------------------------------------------------------------
    def _plot_offer(self, run: SeedRun, ep: Episode) -> Path:
        """What the trainer is shown (drawn now: the judge waits for it), against the demonstrations now;
        the evaluation returns only where the judge asks for them."""
        path = run.run_dir / "offers" / f"episode_{ep.episode:06d}.png"
        reference = run.slot.pool.reference_episode(run.reference)
        return draw_episode_panel(
            path, self.task, ep, reference=reference, show_returns=run.judge.show_returns
        )

    def _finish(self, run: SeedRun) -> None:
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
        """A finished run's closing steps: final plots and artifacts, the MLflow run's end, and a checkpoint
        that records them (a resume of it changes nothing)."""
        self._finish(run)
        run.close_series()
        run.flush_metrics()
        run.tracker.end("FINISHED")
        run.status = "FINISHED"
        self.checkpoint(run, closed=True)

    # --- checkpoints ---------------------------------------------------------------------------------
    def checkpoint(self, run: SeedRun, closed: bool = False) -> Path:
        """Seed ``run``'s checkpoint. Its env stream is the live one while it trains; the one it had when
        it stopped training (or, before its first batch, before the first reset) otherwise."""
        run.flush_metrics()
        live = run.training and run.batches > 0
        state = run.bookkeeping_state() | {
            "algorithm": self.algorithm.seed_state_dict(run.index),
            "env_generator": self.env.core.generators[run.index].get_state() if live else run.env_generator,
            "closed": closed,
        }
        path = save_checkpoint(run.run_dir / CHECKPOINT_NAME, state)
        run.logged_upto = max(run.logged_upto, run.episodes - 1)
        run.batches_logged = max(run.batches_logged, run.batches)
        return path

    @staticmethod
    def _log_extension(run: SeedRun, saved_budget: int) -> None:
        """A resume to a new budget (``episodes=N``) adds it to ``budget.episodes`` at the frames trained so
        far (params are immutable: ``params.episodes`` keeps the first budget); once, however often the
        extended run is resumed before its next checkpoint. A run from before the series gets its first
        budget at frame 0 as well."""
        if run.budget == saved_budget:
            return
        logged = run.tracker.history(BUDGET)
        if logged and logged[-1][1] == run.budget:
            return
        first = [] if logged else [(0, {BUDGET: float(saved_budget)})]
        run.tracker.log_metrics([*first, (run.frames, {BUDGET: float(run.budget)})])

    def _load(self, run: SeedRun, state: dict[str, Any]) -> None:
        run.load_bookkeeping(state)
        self.algorithm.load_seed_state_dict(run.index, state["algorithm"])
        run.episode_tracker.finished = run.episodes
        self.env.core.generators[run.index].set_state(state["env_generator"])
        run.env_generator = state["env_generator"]
