"""Train: ``python -m magaisil.train task=task1 algo=magaisil demos=suboptimal seed=0``.

Sweeps: ``python -m magaisil.train --multirun algo=magaisil,magail demos=optimal,suboptimal seed=0,1,2``
(add ``hydra/launcher=joblib`` to run jobs in parallel, ``hydra/launcher=slurm`` for a cluster).
``seeds=[0,1,2]`` trains those seeds in one process as one batch (magaisil.seeding); each seed has its own run
dir (by default ``.../seeds0-2/seed<k>``, apart from the solo runs), checkpoint and MLflow run, as its
solo run would.
``resume=<run dir>`` continues a stopped job from its last checkpoint, in the same MLflow run and in its
own directory (``magaisil.resume``; a batch: the directory above its ``seed*`` run dirs);
``resume=<run dir> episodes=N`` extends a run to a budget of N. A run dir that already holds a run is never
reused by accident: the new run refuses (``overwrite=true`` replaces it). Ctrl-C or SIGTERM stops a run at
the next batch boundary with a checkpoint (a second Ctrl-C aborts).
A task file of your own: ``--config-dir DIR task=NAME`` for ``DIR/task/NAME.yaml`` (same in every app).
"""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path
from typing import Any

import hydra
import numpy as np
from omegaconf import DictConfig

from magaisil.callbacks import validate_job
from magaisil.cli import job, quiet_libraries, run_app
from magaisil.config import register_configs
from magaisil.preflight import check_fresh_job
from magaisil.resume import ResumePlan, plan_resumes, requeued
from magaisil.rundir import restore_asides, seed_configs

register_configs()
log = logging.getLogger(__name__)
CONF_DIR = str(Path(__file__).resolve().parents[1] / "conf")


def finished_summary(plan: ResumePlan) -> dict[str, Any]:
    """What :func:`train` returns for a finished run it left untouched (read from its checkpoint)."""
    c = plan.state["counters"]
    return {
        "status": "ALREADY_FINISHED",
        "seed": int(plan.config.seed),
        "episodes": c["episodes"],
        "batches": c["batches"],
        "frames": c["frames"],
        "wall_time_s": c["wall_time"],
        "run_dir": str(plan.run_dir),
        "mlflow_run_id": plan.state["mlflow_run_id"],
        "last50": {
            k: float(np.mean(v[-50:])) if v else float("nan") for k, v in plan.state["history"].items()
        },
    }


def job_configs(cfg: DictConfig, overrides: list[str] | None = None) -> tuple[list[DictConfig], list[dict]]:
    """The per-seed configs a job trains, and the summaries of the resumed runs that are already finished
    (left untouched). A fresh job: one config per seed (:func:`magaisil.rundir.seed_configs`); a resume: each
    run's own configuration (:func:`magaisil.resume.plan_resumes`; an extension's new budget reaches its
    ``config.yaml`` when the job is built)."""
    if not cfg.resume:
        return seed_configs(cfg), []
    todo, done = [], []
    for plan in plan_resumes(cfg, overrides):
        if plan.finished:
            log.info(plan.finished_line())
            done.append(finished_summary(plan))
            continue
        todo.append(plan.config)
    return todo, done


def batch_dir(run_dirs: list[str]) -> str:
    """What ``resume=`` takes for these runs: the run dir of a solo run, else the directory above them."""
    return run_dirs[0] if len(run_dirs) == 1 else os.path.commonpath(run_dirs)


def train(cfg: DictConfig, overrides: list[str] | None = None) -> list[dict]:
    """One training job (a solo run or a seed batch); one summary per seed. ``overrides``: the command
    line's (default: the running Hydra job's), which a resume checks against the runs' saved configuration."""
    validate_job(cfg)  # value errors before any run-dir check or heavy import
    quiet_libraries(cfg.verbose, ("torchrl", "mlflow"))  # their INFO lines would break into the bar
    from magaisil.training.build import build_job
    from magaisil.training.interrupt import StopOnSignals
    from magaisil.training.loop import TrainingLoop

    if not cfg.resume and requeued(cfg):  # a Slurm job requeued after preemption continues its runs
        cfg = cfg.copy()
        cfg.resume = batch_dir([str(c.run_dir) for c in seed_configs(cfg)])
    cfgs, results = job_configs(cfg, overrides)
    if not cfgs:
        return results
    try:  # an old run an overwrite set aside comes back if this job fails before its first checkpoint
        if not cfg.resume:  # the demonstrations of the run's world: a user's recording before the shipped one
            from magaisil.demos import locate_store

            check_fresh_job(cfgs[0], demos=False)  # the demonstrations: locate_store checks them
            store = locate_store(cfg)
            for c in cfgs:
                if store is not None:
                    c.demos.path = str(store)
        with StopOnSignals() as stop:  # the build claims fresh run dirs before any MLflow run, or refuses
            results += TrainingLoop(build_job(cfgs)).run()
    except BaseException:
        restore_asides([c.run_dir for c in cfgs])
        raise
    stopped = [r for r in results if r["status"] == "INTERRUPTED"]
    if stopped:
        episodes = ", ".join(str(r["episodes"]) for r in stopped)
        print(
            f"interrupted after {episodes} episodes; resume={batch_dir([r['run_dir'] for r in stopped])}",
            file=sys.stderr,
        )
        stop.hand_on()  # submitit's requeue on a Slurm job (it exits there)
        for r in results:
            r["exit_code"] = stop.exit_code
        return results
    budgets = {str(c.run_dir): int(c.episodes) for c in cfgs}
    for result in results:
        if result["status"] == "ALREADY_FINISHED":
            continue
        r = result["last50"]
        agents = [k.split("/")[1] for k in r if k.startswith("eval_return/")]
        budget = budgets.get(result["run_dir"], result["episodes"])  # the bar stops at it
        past = (
            f" (budget {budget}: the last batch's episodes complete)" if result["episodes"] > budget else ""
        )
        log.info(
            "%s after %d episodes%s (%.0f s): %s; success %.2f. Run dir %s, MLflow %s (run %s)",
            result["status"],
            result["episodes"],
            past,
            result["wall_time_s"],
            ", ".join(f"{a} {r['eval_return/' + a]:.1f}" for a in agents),
            r["episode/success"],
            result["run_dir"],
            result["tracking_uri"],
            result["mlflow_run_id"],
        )
    return results


@hydra.main(config_path=CONF_DIR, config_name="train", version_base="1.3")
@job
def main(cfg: DictConfig) -> float:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    results = train(cfg)
    code = results[0].get("exit_code")
    if code and HydraConfig.get().mode != RunMode.MULTIRUN:
        raise SystemExit(code)  # `make train` must not go on to evaluate a stopped run
    # the sweeper's objective: the seeds' mean of the summed last-50 returns
    sums = [sum(v for k, v in r["last50"].items() if k.startswith("eval_return/")) for r in results]
    return float(sum(sums) / len(sums))


if __name__ == "__main__":
    run_app(main, "magaisil.train")
