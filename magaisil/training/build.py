"""Build a training job from its per-seed configs: everything :class:`~magaisil.training.loop.TrainingLoop`
runs, built complete, in the order the job's random streams depend on.

The order: the batch checked (one configuration but the seed), fresh run directories claimed (their
``config.yaml``, written by :mod:`magaisil.rundir` only), the task, the batched env and its per-seed streams,
the demonstrations, the algorithm, the collector (its first reset draws from the env streams, so their
states are taken before it), the warm start of a fresh job, then one :class:`SeedRun` per seed with its
MLflow run, episode tracker, desk and judge, resumed from its checkpoint or started with one. A build that
fails leaves the directories it claimed free again.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.collectors import Collector

from magaisil.algorithms import Algorithm, SeedSlot, algorithm_class
from magaisil.config import validate_train
from magaisil.data.demos import DemoStore, demo_dynamics, demo_paths
from magaisil.data.episode import Episode, load_episodes
from magaisil.data.rollout import EpisodeTracker
from magaisil.envs.config import env_config
from magaisil.envs.core import FOLLOWER_OBS, LEADER_OBS
from magaisil.envs.geometry import Task, task_from_dict
from magaisil.envs.torchrl_env import FormationEnv
from magaisil.judges import OfferDesk, make_judge, score_for, split_trainer_config
from magaisil.plotting.worker import PlotWorker, draw_episode_panel
from magaisil.rundir import claim_run_dir, drop_aside, release_claim, restore_asides, write_config
from magaisil.training.checkpoint import CHECKPOINT_NAME, load_checkpoint
from magaisil.training.seedrun import SeedRun
from magaisil.training.tracking import Tracker, default_run_name

SHARED_KEYS = ("task", "env", "algo", "demos", "trainer", "model", "episodes", "num_envs", "rollout_steps")


@dataclass
class Job:
    """The parts of a training job: one batched env of S x ``num_envs`` environments (seed-major), one
    algorithm with seed-stacked networks, its collector, one :class:`SeedRun` per seed, the plot worker."""

    cfgs: list[DictConfig]
    task: Task
    env: FormationEnv
    algorithm: Algorithm
    collector: Collector
    runs: list[SeedRun]
    plots: PlotWorker

    @property
    def agents(self) -> list[str]:
        return [a for names in self.env.group_map.values() for a in names]


def check_batch(cfgs: list[DictConfig]) -> None:
    """Each config valid, and the seeds of a batch one configuration in all that the batch shares."""
    for c in cfgs:
        validate_train(OmegaConf.to_object(c))  # type: ignore[arg-type]
    shared = {key: OmegaConf.to_container(cfgs[0], resolve=True)[key] for key in SHARED_KEYS}
    for c in cfgs[1:]:
        plain = OmegaConf.to_container(c, resolve=True)
        for key in SHARED_KEYS:
            if plain[key] != shared[key]:
                raise ValueError(f"the seeds of a batch must share {key!r}; seed {c.seed} differs")


def build_job(cfgs: list[DictConfig]) -> Job:
    """The job of ``cfgs``: one config per seed (:func:`magaisil.rundir.seed_configs` of a job's; a resumed
    batch's each from its own checkpoint, ``resume`` set to its run directory). A solo run is a list of one.
    A fresh run's directory is claimed here (refused if it holds a run; with ``overwrite=true`` the old run
    is set aside, put back if the build fails, and dropped once the new run has its start checkpoint)."""
    check_batch(cfgs)
    fresh = [c for c in cfgs if not c.resume]
    claims = [claim_run_dir(c.run_dir, OmegaConf.to_yaml(c, resolve=True), bool(c.overwrite)) for c in fresh]
    try:
        job = _build(cfgs)
    except BaseException:
        for claim in claims:
            release_claim(claim)
        restore_asides([c.run_dir for c in fresh])
        raise
    for c in fresh:  # each fresh run has its start checkpoint now
        drop_aside(c.run_dir)
    return job


def _build(cfgs: list[DictConfig]) -> Job:
    first, s = cfgs[0], len(cfgs)
    torch.set_num_threads(first.torch_threads)
    device = torch.device(first.device)
    task = task_from_dict(OmegaConf.to_container(first.task, resolve=True), f"task {first.task.name}")
    env = FormationEnv(
        task,
        env_config(OmegaConf.to_container(first.env, resolve=True)),
        num_envs=first.num_envs * s,
        device=device,
    )
    env.core.seed([int(c.seed) for c in cfgs])
    stores, reference = load_demos(first, task, env, s)
    algorithm = algorithm_class(first.algo.name)(cfgs, env, stores, device)
    env_starts = [g.get_state() for g in env.core.generators]  # the first reset draws from them
    collector = Collector(
        env,
        algorithm.policy,
        frames_per_batch=first.num_envs * s * first.rollout_steps,
        total_frames=-1,
        device=device,
        auto_register_policy_transforms=False,
    )
    resumed = any(c.resume for c in cfgs)
    warm = algorithm.warm_start() if not resumed else [{}] * s
    # The periodic figures, drawn off the training thread. Started at the first figure, not
    # here: a short run (most of the test suite) then never pays for the child's matplotlib imports.
    plots = PlotWorker()
    job = Job(cfgs, task, env, algorithm, collector, [], plots)
    try:
        for slot, start, warmed in zip(algorithm.slots, env_starts, warm):
            job.runs.append(open_run(job, slot, start, reference, warmed))
    except BaseException:  # the MLflow runs already opened for the other seeds end FAILED, not RUNNING
        for run in job.runs:
            run.tracker.end("FAILED")
        raise
    if resumed:
        collector.reset()
    return job


def load_demos(cfg: DictConfig, task: Task, env: FormationEnv, s: int) -> tuple[list[DemoStore], Any]:
    """Each seed its own demonstration store (its pool swaps only its demonstrations), and the shipped
    reference episode the plots compare against (None where there is none)."""
    demos_dyn = demo_dynamics(env.cfg.dynamics.model, cfg.demos.get("dynamics"))  # a transfer study's demos
    store_path, ref_path = demo_paths(task.name, cfg.demos.name, cfg.demos.path, demos_dyn)
    expect = {
        "task": task.name,
        "obs_dims": {"leader": LEADER_OBS, "follower": FOLLOWER_OBS},
        "n_actions": env.n_actions,
        "dynamics": demos_dyn,
    }
    reference = load_episodes(ref_path)[0] if ref_path.exists() else None
    return [DemoStore.load(store_path, expect=expect, device="cpu") for _ in range(s)], reference


def open_run(
    job: Job, slot: SeedSlot, env_start: torch.Tensor, reference: Episode | None, warmed: dict[str, float]
) -> SeedRun:
    """Seed ``slot``'s run: resumed from its checkpoint (a new budget recorded), or a fresh one's MLflow
    record and start checkpoint (however early the run stops, it resumes)."""
    c, algorithm = slot.cfg, job.algorithm
    run_dir = Path(c.run_dir)
    state = load_checkpoint(Path(c.resume) / CHECKPOINT_NAME, algorithm.device) if c.resume else None
    tracker = Tracker(
        c.mlflow.tracking_uri,
        c.mlflow.experiment or job.task.name,
        c.mlflow.run_name or default_run_name(run_dir),
        run_id=state["mlflow_run_id"] if state else None,
    )
    try:
        return _open_run(job, slot, env_start, reference, warmed, tracker, state)
    except BaseException:  # a run that failed to start is not left RUNNING in MLflow
        tracker.end("FAILED")
        raise


def _open_run(
    job: Job,
    slot: SeedSlot,
    env_start: torch.Tensor,
    reference: Episode | None,
    warmed: dict[str, float],
    tracker: Tracker,
    state: dict[str, Any] | None,
) -> SeedRun:
    c, algorithm = slot.cfg, job.algorithm
    run_dir = Path(c.run_dir)
    episode_tracker = EpisodeTracker(job.task.name, job.env.group_map, c.num_envs, job.env.cfg.sonar.sectors)
    desk = open_desk(job, slot, reference) if algorithm.uses_judge else None
    run = SeedRun(
        slot,
        job.agents,
        tracker,
        episode_tracker,
        job.env.core.generators[slot.index],
        env_start,
        reference=reference,
        desk=desk,
        state=state,
    )
    if state is not None:
        algorithm.load_seed_state_dict(slot.index, state["algorithm"])
        saved_budget = int(state["config"]["episodes"])
        if run.budget != saved_budget:  # an extension: the run's config says its new budget
            write_config(run_dir, c)
        run.log_extension(saved_budget)
    else:
        run.log_start(warmed)
    if run.episodes >= run.budget:  # resumed from its final checkpoint: only its closing is left
        run.training = False
        algorithm.freeze(slot.index)
    elif state is None:
        run.checkpoint(algorithm)
    return run


def open_desk(job: Job, slot: SeedSlot, reference: Episode | None) -> OfferDesk:
    """The seed's judge and offer desk: its decision log in its run directory, its seed, and the score of
    its own slice of the algorithm (what is asked)."""
    trainer_cfg = OmegaConf.to_container(slot.cfg.trainer, resolve=True)
    trainer_cfg["decision_log"] = str(Path(slot.cfg.run_dir) / "decisions.jsonl")
    if "seed" in trainer_cfg:
        trainer_cfg["seed"] = slot.seed
    policy, trainer_cfg = split_trainer_config(trainer_cfg)
    score = score_for(policy, job.algorithm, slot)  # one line for an algorithm without D
    judge = make_judge(**trainer_cfg)
    return OfferDesk(
        judge,
        slot.store,
        plot=offer_plot(job.task, slot, reference, judge),
        policy=policy,
        score=score,
        run_episodes=int(slot.cfg.episodes),
        seed=slot.seed,
    )


def offer_plot(
    task: Task, slot: SeedSlot, reference: Episode | None, judge: Any
) -> Callable[[Episode], Path]:
    """What the trainer is shown (drawn at once: the judge waits for it), against the demonstrations now;
    the evaluation returns only where the judge asks for them."""
    run_dir = Path(slot.cfg.run_dir)

    def plot(ep: Episode) -> Path:
        path = run_dir / "offers" / f"episode_{ep.episode:06d}.png"
        shown = slot.pool.reference_episode(reference)
        return draw_episode_panel(path, task, ep, reference=shown, show_returns=judge.show_returns)

    return plot
