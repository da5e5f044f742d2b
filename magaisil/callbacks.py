"""The apps' Hydra callbacks (``hydra.callbacks`` in conf/*.yaml): checks before Hydra writes anything.

:class:`CheckBeforeRun` (demos, evaluate) checks an app's config; :class:`RefuseExistingRuns` (train) checks
the config's values, then the resumed run or the run dir, or, for a sweep, the sweep dir and its jobs' run
dirs. Hydra turns a callback's exception into a warning, so a refusal is raised through
:func:`magaisil.cli.refuse` (a SystemExit). Everything here is cheap to import (no torch).
"""

from __future__ import annotations

import copy
import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict
from omegaconf.errors import InterpolationResolutionError, OmegaConfBaseException

from magaisil.cli import refuse
from magaisil.config import validate_app, validate_train
from magaisil.preflight import check_world
from magaisil.resume import plan_resumes
from magaisil.rundir import (
    OutputExistsError,
    existing_run,
    raw_overrides,
    refuse_existing_run,
    seed_configs,
    set_aside,
    settle_stale_asides,
    sweeper_arguments,
)
from magaisil.training.checkpoint import CheckpointError


def check_task_name(config: DictConfig) -> None:
    """A task file must not carry the name of a shipped task it is not (``name: task1`` kept in a copy of
    conf/task/task1.yaml): its runs, demonstrations and MLflow experiment are named by it, so they would
    be mixed up with that task's."""
    choice = OmegaConf.select(config, "hydra.runtime.choices.task", default=None)
    name = OmegaConf.select(config, "task.name", default=None, throw_on_resolution_failure=False)
    shipped = Path(__file__).resolve().parents[1] / "conf" / "task"
    if choice is None or name is None or str(name) == str(choice) or not (shipped / f"{name}.yaml").is_file():
        return
    raise ValueError(
        f"task={choice}: its file says name: {name}, the name of conf/task/{name}.yaml, whose runs, "
        f"demonstrations and MLflow experiment would then be mixed with its own: set name: {choice} in it"
    )


def job_config(config: DictConfig) -> DictConfig | None:
    """The job's own config (Hydra's node left out), resolved; None where it cannot be resolved before
    the job runs (a ``${hydra:...}`` run dir): the job itself then checks."""
    cfg = copy.deepcopy(config)
    with open_dict(cfg):
        cfg.pop("hydra", None)
    try:
        OmegaConf.resolve(cfg)
    except OmegaConfBaseException:
        return None
    return cfg


def occupied_sweep_run_dirs(config: DictConfig, config_name: str | None) -> tuple[list[str], int]:
    """The run dirs of a basic sweep's jobs that already hold a run, and the number of jobs. Jobs whose
    run dir lies in the sweep dir (``${hydra:runtime.output_dir}``) are covered by the sweep-dir check."""
    from hydra import compose
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    if not str(config.hydra.sweeper.get("_target_", "")).endswith("BasicSweeper"):
        return [], 0
    args = [*sweeper_arguments(config.hydra.sweeper), *raw_overrides(config.hydra.overrides.task)]
    raw = OmegaConf.to_container(config, resolve=False)["run_dir"]
    if "hydra:" in str(raw) and not any(a.lstrip("+").startswith("run_dir=") for a in args):
        return [], 0
    try:  # a sweep this cannot expand (a glob over a config group, say): each job still checks its own
        jobs = BasicSweeper.split_arguments(OverridesParser.create().parse_overrides(args), None)[0]
        cfgs = [compose(config_name, overrides=list(overrides)) for overrides in jobs]
    except Exception:
        return [], 0
    occupied = [
        str(cfg.run_dir)
        for cfg in cfgs
        if "hydra:" not in str(OmegaConf.to_container(cfg, resolve=False)["run_dir"])
        and existing_run(Path(str(cfg.run_dir)))
    ]
    return occupied, len(jobs)


def validate_job(cfg: DictConfig) -> None:
    """The training config's value checks (``magaisil.config.validate_train``), before any heavy import."""
    validate_train(OmegaConf.to_object(cfg))  # type: ignore[arg-type]


def preflight_resume(cfg: DictConfig, overrides: list[str]) -> None:
    """Refuse a resume's overrides, or end here (exit 0, one line each) when every run is already finished."""
    try:
        plans = plan_resumes(cfg, overrides)
    except CheckpointError as err:
        refuse(err)
    if all(plan.finished for plan in plans):
        for plan in plans:
            print(plan.finished_line())
        raise SystemExit(0)


def preflight_fresh(cfg: DictConfig) -> None:
    """A fresh job: every check of its settings (:func:`magaisil.preflight.check_fresh_job`), then its
    run dirs (refused if they hold a run); with ``overwrite=true``, and only once all passed, the old runs
    are set aside before Hydra writes into their directories (:func:`magaisil.rundir.set_aside`; the job
    puts them back if it fails before its first checkpoint)."""
    from magaisil.preflight import check_fresh_job

    one_per_seed = seed_configs(cfg)
    check_fresh_job(one_per_seed[0])
    overwrite = bool(cfg.get("overwrite", False))
    for one in one_per_seed:  # every run dir of a seed batch
        settle_stale_asides(str(one.run_dir))
        refuse_existing_run(str(one.run_dir), overwrite, one)
    if overwrite:
        for one in one_per_seed:
            set_aside(str(one.run_dir))


class CheckBeforeRun(Callback):
    """Hydra callback (``hydra.callbacks`` of an app's config): the app's config checks
    (:func:`magaisil.config.validate_app`, then the env's and the task's values) before Hydra creates the
    run dir and writes ``.hydra/`` into it, as the training app's :class:`RefuseExistingRuns` does. A value
    that needs the running job (``${hydra:...}``) is left to the job's check (:func:`magaisil.cli.job`)."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        cfg = copy.deepcopy(config)
        with open_dict(cfg):
            cfg.pop("hydra", None)
        try:
            validate_app(cfg)
            check_world(cfg)
        except InterpolationResolutionError:
            return
        except ValueError as err:
            refuse(err)


class RefuseExistingRuns(Callback):
    """Hydra callback (conf/train.yaml): check before Hydra writes anything (``.hydra/``, the job's log,
    ``multirun.yaml``): first the config's values, then the resumed run or the run dir (or, for a sweep, the
    sweep dir and its jobs' run dirs). Hydra turns a callback's exception into a warning, so a refusal is
    raised through :func:`~magaisil.cli.refuse` (a SystemExit)."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        if "run_dir" in config:
            try:
                check_task_name(config)
            except ValueError as err:
                refuse(err)
        sweep_dir = Path(str(config.hydra.sweep.dir))
        overwrite = bool(config.get("overwrite", False))
        if (sweep_dir / "multirun.yaml").exists() and not overwrite:
            refuse(
                OutputExistsError(
                    f"hydra.sweep.dir={sweep_dir} already holds a sweep (multirun.yaml): another "
                    f"hydra.sweep.dir=... runs the sweep again beside it, overwrite=true replaces its runs; "
                    f"python -m magaisil.report {sweep_dir} reports the one there"
                )
            )
        if "run_dir" not in config or overwrite:
            return
        occupied, n_jobs = occupied_sweep_run_dirs(config, kwargs.get("config_name"))
        if occupied:
            shown = ", ".join(occupied[:3]) + (f" and {len(occupied) - 3} more" if len(occupied) > 3 else "")
            refuse(
                OutputExistsError(
                    f"{len(occupied)} of this sweep's {n_jobs} jobs would reuse run dirs that already hold "
                    f"runs ({shown}): run_dir='${{hydra:runtime.output_dir}}' gives each job its own "
                    f"directory in the sweep dir (as conf/experiment/*.yaml do); overwrite=true replaces them"
                )
            )

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        if "run_dir" in config:  # the training app: the command that reports this sweep
            print(f"report: python -m magaisil.report {Path(str(config.hydra.sweep.dir))}", file=sys.stderr)

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        """Before Hydra writes ``.hydra/`` into the run dir (``hydra.run.dir`` is the resumed run or
        ``${run_dir}``): value errors first, then the resume or the run dir."""
        if "run_dir" not in config:
            return
        cfg = job_config(config)
        if cfg is None:
            return
        try:
            check_task_name(config)
            validate_job(cfg)
            if cfg.get("resume"):
                preflight_resume(cfg, raw_overrides(config.hydra.overrides.task))
            else:
                preflight_fresh(cfg)
        except Exception as err:  # a value, a file, a checkpoint, a demonstrations file: one line each
            refuse(err)
