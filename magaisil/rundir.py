"""Nothing a user runs overwrites earlier work: run directories, evaluations, datasets and sweeps.

A new run into a directory that already holds one refuses before anything is written (no MLflow run, no
file), naming what is there and the ways on; ``overwrite=true`` replaces it, ``resume=<dir>`` continues it.
A run claims its directory by creating ``config.yaml`` exclusively, so two parallel jobs that resolve to
the same directory cannot both start in it.
"""

from __future__ import annotations

import copy
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict
from omegaconf.errors import OmegaConfBaseException

from magaisil.cli import refuse

CHECKPOINT_NAME = "checkpoint.pt"
CLAIM = "config.yaml"
# What a run leaves in its directory (the training loop's files and evaluate's default output):
# ``overwrite=true`` removes exactly these, never anything else a user may have put there.
RUN_FILES = (CHECKPOINT_NAME, CHECKPOINT_NAME + ".tmp", CLAIM, "decisions.jsonl")
RUN_DIRS = ("plots", "offers", "eval")


def _first_set(*values: Any) -> Any:
    """``${magaisil.first_set:${resume},${run_dir}}``: a resumed job's Hydra dir is the run it resumes."""
    return next((v for v in values if v not in (None, "")), None)


def _hydra_subdir(resume: Any) -> str:
    """A resume keeps the run's first ``.hydra/`` files and puts its own beside them."""
    return ".hydra" if resume in (None, "") else f".hydra/resume-{time.strftime('%Y-%m-%d_%H-%M-%S')}"


# What a run is when the label does not say otherwise: conf/env/default.yaml's vehicle model and formation
# (tests/test_train_app.py checks these against the file).
DEFAULT_DYNAMICS, DEFAULT_FOLLOWERS = "nomoto", 1


def run_label(
    base: Any, dynamics: Any = DEFAULT_DYNAMICS, followers: Any = 1, demos_dynamics: Any = None
) -> str:
    """``${magaisil.run_label:${label},${env.dynamics.model},${env.num_followers},${demos.dynamics}}``:
    ``base`` with a part for each setting that is not the default and that ``base`` does not name yet
    (``-manoeuvring``, ``-nomoto_demos`` for another model's demonstrations, ``-2followers``), so runs that
    differ in them never share a label or a run dir, and a default run keeps ``<algo>-<demos>``."""
    parts = []
    if dynamics not in (None, "", DEFAULT_DYNAMICS):
        parts.append(str(dynamics))
    if demos_dynamics not in (None, "", dynamics):
        parts.append(f"{demos_dynamics}_demos")
    if followers not in (None, "") and int(followers) != DEFAULT_FOLLOWERS:
        parts.append(f"{int(followers)}followers")
    tokens = str(base).split("-")
    return "-".join([str(base), *(p for p in parts if p not in tokens)])


for _name, _fn in (
    ("magaisil.first_set", _first_set),
    ("magaisil.hydra_subdir", _hydra_subdir),
    ("magaisil.run_label", run_label),
):
    if not OmegaConf.has_resolver(_name):
        OmegaConf.register_new_resolver(_name, _fn)


class OutputExistsError(FileExistsError):
    """An output that holds earlier work; the message says what is there and how to go on."""


def existing_run(run_dir: Path) -> list[str]:
    """The run files already in ``run_dir`` (empty when it holds no run)."""
    return [name for name in (CHECKPOINT_NAME, CLAIM) if (run_dir / name).is_file()]


# Keys two configs of one run may differ in (what ``resume=`` takes, where the run is, and the located
# demonstrations file, which a job fills in after this check): any other difference is another run.
NOT_THE_RUN = ("episodes", "device", "progress", "verbose", "stop_after_batches", "resume", "run_dir")
NOT_THE_RUN += ("overwrite", "demos.path")


def _flat(node: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(node, dict):
        return {prefix: node}
    out: dict[str, Any] = {}
    for key, value in node.items():
        out |= _flat(value, f"{prefix}{key}.") if isinstance(value, dict) else {f"{prefix}{key}": value}
    return out


def differences(here: Any, run_dir: Path) -> list[str]:
    """The settings (``key: there -> here``) in which the config ``here`` is another run than the one in
    ``run_dir`` (its ``config.yaml``); keys only one of them has are left out (a field added since)."""
    try:
        there = OmegaConf.to_container(OmegaConf.load(run_dir / CLAIM), resolve=False)
        here = OmegaConf.to_container(here, resolve=True) if OmegaConf.is_config(here) else dict(here)
    except (OSError, OmegaConfBaseException, TypeError, ValueError):
        return []
    a, b = _flat(there), _flat(here)
    keep = [k for k in b if k in a and not k.startswith(tuple(f"{n}." for n in NOT_THE_RUN))]
    return [f"{k}: {a[k]} -> {b[k]}" for k in keep if k not in NOT_THE_RUN and a[k] != b[k]]


def refuse_existing_run(run_dir: str | Path, overwrite: bool, config: Any = None) -> None:
    """Refuse a new run into a directory that holds one. With the new run's ``config``, a run there that
    is another configuration is named as such (``resume=`` would refuse it), not offered for resuming."""
    run_dir = Path(run_dir)
    found = existing_run(run_dir)
    if found == [CLAIM] and not overwrite:
        raise OutputExistsError(
            f"run_dir={run_dir} holds a run that stopped before its first checkpoint ({CLAIM} only, nothing "
            f"to resume): overwrite=true starts it again; another run_dir=... keeps it"
        )
    if not found or overwrite:
        return
    changed = differences(config, run_dir) if config is not None else []
    budget = _budget(config, run_dir)
    if changed:
        shown = "; ".join(changed[:3]) + (f"; and {len(changed) - 3} more" if len(changed) > 3 else "")
        raise OutputExistsError(
            f"run_dir={run_dir} already holds another run ({shown}): another run_dir=... (or label=..., "
            f"for the default run dir) keeps both; overwrite=true replaces it"
        )
    raise OutputExistsError(
        f"run_dir={run_dir} already holds a run ({', '.join(found)}): resume={run_dir}{budget} continues it; "
        f"another run_dir=... or overwrite=true replaces it"
    )


def _budget(config: Any, run_dir: Path) -> str:
    """`` episodes=N`` when the new run asks a larger budget than the one there (the resume that extends)."""
    try:
        here, there = int(config.episodes), int(OmegaConf.load(run_dir / CLAIM).episodes)
    except Exception:  # no config, or a config.yaml this cannot read: the plain advice
        return ""
    return f" episodes={here}" if here > there else ""


def clear_run(run_dir: Path) -> None:
    """Remove an earlier run's files (``overwrite=true``): a stale decision log or plot must not leak in."""
    for name in RUN_FILES:
        (run_dir / name).unlink(missing_ok=True)
    for name in RUN_DIRS:
        shutil.rmtree(run_dir / name, ignore_errors=True)


def claim_run_dir(run_dir: str | Path, config_yaml: str, overwrite: bool) -> Path:
    """Refuse, or clear (overwrite) and claim ``run_dir`` by writing its ``config.yaml`` exclusively."""
    run_dir = Path(run_dir)
    refuse_existing_run(run_dir, overwrite, OmegaConf.create(config_yaml))
    if overwrite:
        clear_run(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    try:
        fd = os.open(run_dir / CLAIM, os.O_WRONLY | os.O_CREAT | os.O_EXCL)
    except FileExistsError:  # another job claimed it between our check and now
        refuse_existing_run(run_dir, overwrite=False)
        raise
    with os.fdopen(fd, "w") as fh:
        fh.write(config_yaml)
    return run_dir / CLAIM


def release_claim(claim: Path) -> None:
    """A run that failed before its first checkpoint leaves its directory free again."""
    if not (claim.parent / CHECKPOINT_NAME).exists():
        claim.unlink(missing_ok=True)


def refuse_existing_output(path: str | Path, field: str, overwrite: bool) -> None:
    """An evaluation's metrics or a demonstration store is only replaced with ``overwrite=true``."""
    if Path(path).exists() and not overwrite:
        raise OutputExistsError(
            f"{path} already exists: overwrite=true replaces it, or another {field}=... keeps it"
        )


def raw_overrides(overrides: Any) -> list[str]:
    """Command-line overrides as typed: an override's value may itself be an interpolation
    (``run_dir='${hydra:runtime.output_dir}'``), which iterating the ListConfig would try to resolve,
    outside a running job (a callback, a report) where Hydra's resolver is not set."""
    if OmegaConf.is_config(overrides):
        overrides = OmegaConf.to_container(overrides, resolve=False)
    return [str(o) for o in overrides or ()]


def sweeper_arguments(sweeper: Any) -> list[str]:
    """The basic sweeper's ``params`` (``hydra.sweeper.params``, e.g. a preset's) as overrides, unresolved."""
    params = sweeper.get("params") if sweeper is not None else None
    if OmegaConf.is_config(params):
        params = OmegaConf.to_container(params, resolve=False)
    return [f"{k}={v}" for k, v in (params or {}).items()]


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
        from magaisil.resume import ResumeError

        cfg = job_config(config)
        if cfg is None:
            return
        try:
            check_task_name(config)
            validate_job(cfg)
            if cfg.get("resume"):
                preflight_resume(cfg, raw_overrides(config.hydra.overrides.task))
            else:
                for one in seed_configs(cfg):  # every run dir of a seed batch
                    refuse_existing_run(str(one.run_dir), bool(cfg.get("overwrite", False)), one)
        except (ValueError, OutputExistsError, ResumeError) as err:
            refuse(err)


def validate_job(cfg: DictConfig) -> None:
    """The training config's value checks (``magaisil.config.validate_train``), before any heavy import."""
    from magaisil.config import validate_train

    validate_train(OmegaConf.to_object(cfg))  # type: ignore[arg-type]


def preflight_resume(cfg: DictConfig, overrides: list[str]) -> None:
    """Refuse a resume's overrides, or end here (exit 0, one line each) when every run is already finished."""
    from magaisil.resume import plan_resumes
    from magaisil.training.checkpoint import CheckpointError

    try:
        plans = plan_resumes(cfg, overrides)
    except CheckpointError as err:
        refuse(err)
    if all(plan.finished for plan in plans):
        for plan in plans:
            print(plan.finished_line())
        raise SystemExit(0)


def batch_seeds(cfg: DictConfig) -> list[int]:
    """The seeds a job trains: ``seeds`` when given, else the one ``seed``."""
    seeds = cfg.get("seeds", None)
    return [int(cfg.seed)] if seeds is None else [int(s) for s in seeds]


def seed_configs(cfg: DictConfig) -> list[DictConfig]:
    """One config per seed of ``cfg``: ``seed`` set, ``seeds`` cleared, every interpolation (``run_dir``,
    the MLflow run name) resolving as that seed's solo run would; ``/seed<k>`` is appended to a ``run_dir``
    that does not depend on the seed, so that a batch never shares a directory."""
    out = []
    for seed in batch_seeds(cfg):
        c = copy.deepcopy(cfg)
        c.seed, c.seeds = seed, None
        out.append(c)
    dirs = [str(c.run_dir) for c in out]
    if len(set(dirs)) < len(dirs):
        for c, d in zip(out, dirs):
            c.run_dir = str(Path(d) / f"seed{c.seed}")
    return out
