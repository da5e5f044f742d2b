"""Nothing a user runs overwrites earlier work: run directories, evaluations, datasets and sweeps.

A new run into a directory that already holds one refuses before anything is written (no MLflow run, no
file), naming what is there and the ways on; ``overwrite=true`` replaces it, ``resume=<dir>`` continues it.
A run claims its directory by creating ``config.yaml`` exclusively, so two parallel jobs that resolve to
the same directory cannot both start in it.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from magaisil.cli import AppError
from magaisil.training.checkpoint import CHECKPOINT_NAME

# What a run leaves in its directory (the training loop's files and evaluate's default output):
# ``overwrite=true`` removes exactly these, never anything else a user may have put there.
RUN_FILES = (CHECKPOINT_NAME, CHECKPOINT_NAME + ".tmp", "config.yaml", "decisions.jsonl")
RUN_DIRS = ("plots", "offers", "eval")
CLAIM = "config.yaml"


class OutputExistsError(FileExistsError):
    """An output that holds earlier work; the message says what is there and how to go on."""


def existing_run(run_dir: Path) -> list[str]:
    """The run files already in ``run_dir`` (empty when it holds no run)."""
    return [name for name in (CHECKPOINT_NAME, CLAIM) if (run_dir / name).is_file()]


def refuse_existing_run(run_dir: str | Path, overwrite: bool) -> None:
    run_dir = Path(run_dir)
    found = existing_run(run_dir)
    if found and not overwrite:
        raise OutputExistsError(
            f"run_dir={run_dir} already holds a run ({', '.join(found)}): resume={run_dir} continues it; "
            f"another run_dir=... or overwrite=true replaces it"
        )


def clear_run(run_dir: Path) -> None:
    """Remove an earlier run's files (``overwrite=true``): a stale decision log or plot must not leak in."""
    for name in RUN_FILES:
        (run_dir / name).unlink(missing_ok=True)
    for name in RUN_DIRS:
        shutil.rmtree(run_dir / name, ignore_errors=True)


def claim_run_dir(run_dir: str | Path, config_yaml: str, overwrite: bool) -> Path:
    """Refuse, or clear (overwrite) and claim ``run_dir`` by writing its ``config.yaml`` exclusively."""
    run_dir = Path(run_dir)
    refuse_existing_run(run_dir, overwrite)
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


class RefuseExistingRuns(Callback):
    """Hydra callback (conf/train.yaml): refuse before Hydra writes anything (``.hydra/``, the job's log,
    ``multirun.yaml``) into a run dir or a sweep dir that holds earlier work. Hydra turns a callback's
    exception into a warning, so the refusal is raised as :class:`~magaisil.cli.AppError` (a SystemExit)."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(str(config.hydra.sweep.dir))
        if (sweep_dir / "multirun.yaml").exists() and not config.get("overwrite", False):
            raise AppError(
                OutputExistsError(
                    f"hydra.sweep.dir={sweep_dir} already holds a sweep (multirun.yaml): another "
                    f"hydra.sweep.dir=... keeps it; overwrite=true replaces its runs"
                )
            )

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        """Before Hydra writes ``.hydra/`` into the run dir (``hydra.run.dir`` is ``${run_dir}``)."""
        if not config.get("resume") and "run_dir" in config:
            try:
                refuse_existing_run(str(config.run_dir), bool(config.get("overwrite", False)))
            except OutputExistsError as err:
                raise AppError(err) from err
