"""Nothing a user runs overwrites earlier work: run directories, evaluations, datasets and sweeps.

A new run into a directory that already holds one refuses before anything is written (no MLflow run, no
file), naming what is there and the ways on; ``overwrite=true`` replaces it, ``resume=<dir>`` continues it.
A run claims its directory by creating ``config.yaml`` exclusively, so two parallel jobs that resolve to
the same directory cannot both start in it; the claim gives the directory its identity (``run_id``, which
every checkpoint records). An overwrite is a transaction: the old run is moved aside (a sibling
``.<name>.replaced-<pid>``) only once every check of the new settings has passed, put back if the new run
fails before its first checkpoint, and removed once it has one (:func:`set_aside`, :func:`restore_aside`,
:func:`drop_aside`). The checks run before Hydra writes anything, from the
training app's callback (:class:`magaisil.callbacks.RefuseExistingRuns`), so this module is cheap to import.
"""

from __future__ import annotations

import copy
import os
import shutil
import time
import uuid
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

# What a run is when its label does not say otherwise: conf/env/default.yaml's vehicle model and formation,
# as a dataset's name (tests/test_train_app.py checks them against the file).
from magaisil.data.names import DEFAULT_DYNAMICS, DEFAULT_FOLLOWERS, formation_part
from magaisil.training.checkpoint import CHECKPOINT_FILES, CHECKPOINT_NAME, RUN_ID

CLAIM = "config.yaml"
# What a run leaves in its directory (the training loop's files, Hydra's, and evaluate's default output):
# ``overwrite=true`` replaces exactly these; anything else a user put there moves into the new run.
RUN_FILES = (*CHECKPOINT_FILES, CLAIM, RUN_ID, "decisions.jsonl", "train.log")
RUN_DIRS = ("plots", "offers", "eval", ".hydra")
ASIDE = ".replaced-"  # an old run moved aside by an overwrite: .<name>.replaced-<pid> beside it


def _first_set(*values: Any) -> Any:
    """``${magaisil.first_set:${resume},${run_dir}}``: a resumed job's Hydra dir is the run it resumes."""
    return next((v for v in values if v not in (None, "")), None)


def _hydra_subdir(resume: Any) -> str:
    """A resume keeps the run's first ``.hydra/`` files and puts its own beside them."""
    return ".hydra" if resume in (None, "") else f".hydra/resume-{time.strftime('%Y-%m-%d_%H-%M-%S')}"


def run_label(
    base: Any,
    dynamics: Any = DEFAULT_DYNAMICS,
    followers: Any = DEFAULT_FOLLOWERS,
    demos_dynamics: Any = None,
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
    if formation_part(followers):
        parts.append(formation_part(followers))
    tokens = str(base).split("-")
    return "-".join([str(base), *(p for p in parts if p not in tokens)])


def batch_name(seeds: list[int]) -> str:
    """A seed batch's directory name: ``seeds0-9`` for consecutive seeds, else ``seeds0_3_7``."""
    seeds = [int(s) for s in seeds]
    if seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"seeds{seeds[0]}-{seeds[-1]}"
    return "seeds" + "_".join(str(s) for s in seeds)


def seed_dir(seeds: Any, seed: Any) -> str:
    """``${magaisil.seed_dir:${seeds},${seed}}``: a solo run's ``seed<k>``, a batch's seed k in the batch's
    own directory (``seeds0-9/seed<k>``), so that a batch never shares a run dir with the solo run of its
    first seed, and ``resume=`` the batch's directory names its runs only."""
    seeds = [] if seeds in (None, "") else list(seeds)
    return f"seed{seed}" if len(seeds) <= 1 else f"{batch_name(seeds)}/seed{seed}"


for _name, _fn in (
    ("magaisil.first_set", _first_set),
    ("magaisil.hydra_subdir", _hydra_subdir),
    ("magaisil.run_label", run_label),
    ("magaisil.seed_dir", seed_dir),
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


def aside_path(run_dir: str | Path, pid: int | None = None) -> Path:
    """Where this process (or ``pid``) keeps the old run of ``run_dir`` while an overwrite is undecided."""
    run_dir = Path(run_dir)
    return run_dir.parent / f".{run_dir.name}{ASIDE}{os.getpid() if pid is None else pid}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def settle_stale_asides(run_dir: str | Path) -> None:
    """An overwrite whose process died (killed) before it decided: its new run without a checkpoint gives
    the old run back; one with a checkpoint keeps the new run."""
    run_dir = Path(run_dir)
    for aside in run_dir.parent.glob(f".{run_dir.name}{ASIDE}*"):
        pid = aside.name.rpartition(ASIDE)[2]
        if not pid.isdigit() or int(pid) == os.getpid() or _alive(int(pid)):
            continue
        if (run_dir / CHECKPOINT_NAME).is_file():
            drop_aside(run_dir, int(pid))
        else:
            restore_aside(run_dir, int(pid))


def set_aside(run_dir: str | Path) -> Path | None:
    """Move the run in ``run_dir`` aside (``overwrite=true``, every check passed): the whole directory, to a
    sibling, so that nothing of it changes until :func:`drop_aside` or :func:`restore_aside`. None when
    there is no run to keep; the path it is kept at otherwise (this process's, if already aside)."""
    run_dir = Path(run_dir)
    aside = aside_path(run_dir)
    if aside.is_dir():
        return aside
    if not existing_run(run_dir):
        return None
    os.rename(run_dir, aside)
    return aside


def restore_aside(run_dir: str | Path, pid: int | None = None) -> bool:
    """The new run failed before its first checkpoint: what it created goes, the old run comes back as it
    was, byte for byte. False when nothing of this process (or ``pid``) was aside."""
    run_dir, aside = Path(run_dir), aside_path(run_dir, pid)
    if not aside.is_dir():
        return False
    if run_dir.exists():
        shutil.rmtree(run_dir)  # only the new run's start: the directory was created after the move
    os.rename(aside, run_dir)
    return True


def restore_asides(run_dirs: list[Any]) -> None:
    """The old runs this process set aside for ``run_dirs`` (an overwrite) back in place where the new run
    has no checkpoint yet: a job that fails before its first checkpoint loses nothing."""
    for run_dir in run_dirs:
        if not (Path(str(run_dir)) / CHECKPOINT_NAME).is_file():
            restore_aside(str(run_dir))


def drop_aside(run_dir: str | Path, pid: int | None = None) -> None:
    """The new run has its first checkpoint: the old run's files go, what a user put beside them (not a
    run's file) moves into the new run's directory."""
    run_dir, aside = Path(run_dir), aside_path(run_dir, pid)
    if not aside.is_dir():
        return
    for entry in aside.iterdir():
        if entry.name not in (*RUN_FILES, *RUN_DIRS) and not (run_dir / entry.name).exists():
            os.rename(entry, run_dir / entry.name)
    shutil.rmtree(aside)


def this_jobs_hydra_files(run_dir: Path) -> tuple[str, ...]:
    """What the running Hydra job wrote into ``run_dir`` before the job began (its ``.hydra/`` and log),
    where ``run_dir`` is the job's output dir (a sweep's ``run_dir='${hydra:runtime.output_dir}'``)."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return ()
    hydra = HydraConfig.get()
    if Path(str(hydra.runtime.output_dir)).resolve() != run_dir.resolve():
        return ()
    subdir = () if hydra.output_subdir is None else (str(hydra.output_subdir),)
    return (*subdir, f"{hydra.job.name}.log")


def claim_run_dir(run_dir: str | Path, config_yaml: str, overwrite: bool) -> Path:
    """Refuse, or set aside (overwrite) and claim ``run_dir`` by writing its ``config.yaml`` exclusively,
    then its ``run_id`` (the directory's identity, which its checkpoints record)."""
    run_dir = Path(run_dir)
    settle_stale_asides(run_dir)
    refuse_existing_run(run_dir, overwrite, OmegaConf.create(config_yaml))
    aside = set_aside(run_dir) if overwrite else None
    run_dir.mkdir(parents=True, exist_ok=True)
    for name in this_jobs_hydra_files(run_dir) if aside is not None else ():
        if (aside / name).exists() and not (run_dir / name).exists():  # Hydra wrote them for this job
            os.rename(aside / name, run_dir / name)
    try:
        fd = os.open(run_dir / CLAIM, os.O_WRONLY | os.O_CREAT | os.O_EXCL)
    except FileExistsError:  # another job claimed it between our check and now
        refuse_existing_run(run_dir, overwrite=False)
        raise
    with os.fdopen(fd, "w") as fh:
        fh.write(config_yaml)
    (run_dir / RUN_ID).write_text(uuid.uuid4().hex + "\n")
    return run_dir / CLAIM


def write_config(run_dir: str | Path, cfg: DictConfig) -> Path:
    """Rewrite a claimed run's ``config.yaml`` (a resume that extends its budget). This module is the one
    writer of the file: :func:`claim_run_dir` creates it, this replaces it."""
    path = Path(run_dir) / CLAIM
    path.write_text(OmegaConf.to_yaml(cfg, resolve=True))
    return path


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


def batch_seeds(cfg: DictConfig) -> list[int]:
    """The seeds a job trains: ``seeds`` when given, else ``[seed]``: the one place a solo run becomes a
    batch of one (``seed`` is sugar; :func:`magaisil.config.validate_train` refuses the two disagreeing)."""
    seeds = cfg.get("seeds", None)
    return [int(cfg.seed)] if seeds is None else [int(s) for s in seeds]


def seed_configs(cfg: DictConfig) -> list[DictConfig]:
    """One config per seed of ``cfg``: ``seed`` set, ``seeds`` cleared, every interpolation (the MLflow run
    name) resolving as that seed's solo run would, but a batch's ``run_dir`` as the batch resolves it (the
    default: ``.../seeds0-9/seed<k>``); ``/seed<k>`` is appended to a ``run_dir`` that does not depend on
    the seed, so that a batch never shares a directory."""
    out, seeds = [], batch_seeds(cfg)
    for seed in seeds:
        c = copy.deepcopy(cfg)
        c.seed = seed
        batch_run_dir = str(c.run_dir)  # resolved while the batch's seeds are set (its own directory)
        c.seeds = None
        if len(seeds) > 1:
            c.run_dir = batch_run_dir
        out.append(c)
    dirs = [str(c.run_dir) for c in out]
    if len(set(dirs)) < len(dirs):
        for c, d in zip(out, dirs):
            c.run_dir = str(Path(d) / f"seed{c.seed}")
    return out
