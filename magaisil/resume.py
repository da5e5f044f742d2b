"""What ``resume=<run dir>`` runs: the run's own configuration, and nothing else, or a one-line refusal.

A run is its directory: its checkpoint records the run id its directory was claimed with and where it was
saved (:func:`magaisil.training.checkpoint.run_identity`). A checkpoint that another run's directory holds
(copied into it), or a directory copied whole (``cp -r A B`` while ``A`` still holds the run) is refused
in one line: resuming both copies would write one MLflow run twice (:func:`check_identity`); a directory
moved (``A`` gone) resumes. A checkpoint of another configuration than its directory's ``config.yaml`` is
refused naming the settings that differ.

A resumed job runs the configuration it was started with. An override given with ``resume=`` is refused,
naming it, when it would change that configuration; only :data:`SAFE_ON_RESUME` may change (``episodes``
extends the budget of a run, finished or not). A finished run (its budget reached and its closing steps
done) is left as it is. A Slurm job that submitit requeued after a preemption or a timeout resumes its own
run directory by itself (Slurm sets ``SLURM_RESTART_COUNT`` in a requeued job).

Everything here is cheap to import: the Hydra callback runs it before Hydra writes into any directory.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf, open_dict

from magaisil.config import typed_train_config
from magaisil.rundir import CLAIM, differences, raw_overrides
from magaisil.training.checkpoint import CHECKPOINT_NAME, IDENTITY, RUN_ID, load_checkpoint, run_identity

# Keys a resume may change: the budget (extends the run), where it runs and what the console shows;
# ``stop_after_batches`` is the tests' simulated crash. ``resume`` and ``run_dir`` name the run itself.
SAFE_ON_RESUME = ("episodes", "device", "progress", "verbose", "stop_after_batches")
_ITSELF = ("resume", "run_dir")
_ABSENT = object()


class ResumeError(ValueError):
    """A resume that cannot go on; the message says why and what works."""


@dataclass
class ResumePlan:
    run_dir: Path
    config: DictConfig  # what the resumed job runs (typed, validated like a fresh one)
    episodes_done: int
    finished: bool  # budget reached and closing done: nothing to do
    state: dict[str, Any]

    def finished_line(self) -> str:
        done, budget = self.episodes_done, self.config.episodes
        past = "; its last batch's episodes complete" if done > budget else ""
        return (
            f"run {self.run_dir} is finished ({done} episodes, budget {budget}{past}): nothing changed; "
            f"resume={self.run_dir} episodes=N with N > {done} extends it"
        )


def no_checkpoint_reason(run_dir: Path) -> str:
    """Why ``run_dir`` cannot be resumed, with the one way on (never the refusal of a new run)."""
    if not run_dir.is_dir():
        return f"resume={run_dir}: no such run directory"
    if (run_dir / CLAIM).is_file():
        return (
            f"resume={run_dir}: the run there stopped before its first checkpoint ({CLAIM} only), so there "
            f"is nothing to continue: run_dir={run_dir} overwrite=true starts it again"
        )
    return f"resume={run_dir}: no {CHECKPOINT_NAME} there, so it holds no run to continue"


def check_resumable(run_dir: str | Path) -> Path:
    """The checkpoint file of ``run_dir``, or :class:`ResumeError` (cheap: no torch import)."""
    path = Path(run_dir) / CHECKPOINT_NAME
    if not path.is_file():
        raise ResumeError(no_checkpoint_reason(Path(run_dir)))
    return path


def requeued(cfg: DictConfig) -> bool:
    """A Slurm job requeued after preemption or timeout, whose run directory holds its checkpoint."""
    restarts = os.environ.get("SLURM_RESTART_COUNT", "0")
    return restarts not in ("", "0") and (Path(str(cfg.run_dir)) / CHECKPOINT_NAME).is_file()


def _plain(node: Any) -> Any:
    return OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node


def _without(cfg: DictConfig, keys: tuple[str, ...]) -> dict[str, Any]:
    trimmed = copy.deepcopy(cfg)
    with open_dict(trimmed):
        for key in keys:
            trimmed.pop(key, None)
    return OmegaConf.to_container(trimmed, resolve=True)


def _trim(value: Any, paths: tuple[str, ...]) -> Any:
    """``value`` (plain) without the dotted ``paths`` inside it."""
    if not paths or not isinstance(value, dict):
        return value
    value = copy.deepcopy(value)
    for path in paths:
        *parents, leaf = path.split(".")
        node = value
        for p in parents:
            node = node.get(p, {}) if isinstance(node, dict) else {}
        if isinstance(node, dict):
            node.pop(leaf, None)
    return value


def changed_overrides(cfg: DictConfig, saved: DictConfig, overrides: list[str]) -> list[str]:
    """The command-line overrides that would change the saved configuration (safe keys left out)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    changed = []
    parsed = OverridesParser.create().parse_overrides(overrides)
    keys = [o.key_or_group for o in parsed]
    for override in parsed:
        key = override.key_or_group
        if key.startswith("hydra") or key in (*SAFE_ON_RESUME, *_ITSELF):
            continue
        new = OmegaConf.select(cfg, key, default=_ABSENT)
        if override.is_delete() or new is _ABSENT:  # a deletion, or a group of the global package
            skip = ("hydra", *SAFE_ON_RESUME, *_ITSELF)
            differs = override.is_delete() or _without(cfg, skip) != _without(saved, skip)
        else:  # a group (algo=...) is compared without the keys that other overrides set inside it
            inner = tuple(k[len(key) + 1 :] for k in keys if k.startswith(key + "."))
            differs = _trim(_plain(new), inner) != _trim(
                _plain(OmegaConf.select(saved, key, default=None)), inner
            )
        if differs:
            changed.append(override.input_line or key)
    return changed


def hydra_overrides() -> list[str]:
    """The command line's overrides of the running Hydra job ([] from the Python API)."""
    from hydra.core.hydra_config import HydraConfig

    return raw_overrides(HydraConfig.get().overrides.task) if HydraConfig.initialized() else []


def resume_dirs(path: Path) -> list[Path]:
    """The runs ``resume=`` names: a run directory (its checkpoint), or the directory above a seed batch's
    runs (every ``seed*/checkpoint.pt`` in it), in seed order."""
    if (path / CHECKPOINT_NAME).is_file():
        return [path]
    found = [p.parent for p in path.glob(f"seed*/{CHECKPOINT_NAME}")]
    if not found:
        check_resumable(path)  # raises, naming why
    return sorted(found, key=lambda d: (len(d.name), d.name))


def plan_resumes(cfg: DictConfig, overrides: list[str] | None = None) -> list[ResumePlan]:
    """:func:`plan_resume` of every run ``cfg.resume`` names (one, or a seed batch's)."""
    plans = []
    for run_dir in resume_dirs(Path(str(cfg.resume))):
        one = copy.deepcopy(cfg)
        one.resume = str(run_dir)
        plans.append(plan_resume(one, overrides))
    return plans


def started_with(run_dir: Path) -> set[str]:
    """The overrides the run was started with: its first ``.hydra/overrides.yaml`` (a seed batch's is in the
    directory above its runs); empty where Hydra wrote it elsewhere (a sweep job's run dir of its own)."""
    for where in (run_dir, run_dir.parent):
        path = where / ".hydra" / "overrides.yaml"
        if path.is_file():
            try:
                return set(raw_overrides(OmegaConf.load(path)))
            except Exception:  # an unreadable file: every override is compared, as without one
                return set()
    return set()


def check_identity(run_dir: Path, state: dict[str, Any]) -> None:
    """Refuse a checkpoint that is not this directory's run (:class:`ResumeError`, one line): one copied
    from another run, a copy of a run whose original still holds it, or one of another configuration than
    the directory's ``config.yaml``. A checkpoint saved before run ids passes the first two checks."""
    recorded, here = state.get(IDENTITY), run_identity(run_dir)
    if recorded is not None:
        origin = Path(recorded["dir"])
        if here is None or here["run_id"] != recorded["run_id"]:
            raise ResumeError(
                f"resume={run_dir}: its {CHECKPOINT_NAME} is the run claimed in {origin}, not this "
                f"directory's (its {RUN_ID} {'is missing' if here is None else 'differs'}): a checkpoint "
                f"copied from another run; resume={origin} continues that run"
            )
        original = run_identity(origin)
        if origin != run_dir.resolve() and original is not None and original["run_id"] == here["run_id"]:
            raise ResumeError(
                f"resume={run_dir}: a copy of the run in {origin}, which still holds it (same {RUN_ID}); "
                f"both would continue one MLflow run: resume={origin} continues it, run_dir={run_dir} "
                f"overwrite=true starts a new run here"
            )
    changed = differences(state["config"], run_dir)
    if changed:
        raise ResumeError(
            f"resume={run_dir}: its {CHECKPOINT_NAME} is another configuration than its {CLAIM} "
            f"({CLAIM} -> {CHECKPOINT_NAME}: {'; '.join(changed[:3])}): a checkpoint copied from another run"
        )


def plan_resume(cfg: DictConfig, overrides: list[str] | None = None) -> ResumePlan:
    """The resumed job's configuration: the saved one, with the safe keys taken from ``cfg`` (``episodes``
    and ``device`` only where ``overrides`` give them) and the run directory being ``cfg.resume``."""
    run_dir = Path(str(cfg.resume))
    state = load_checkpoint(check_resumable(run_dir))
    check_identity(run_dir, state)
    saved = typed_train_config(state["config"])
    overrides = hydra_overrides() if overrides is None else list(overrides)
    # An override the run was started with is no change (`make train TRAIN_ARGS=resume=...` repeats the
    # `algo=magaisil ...` of its first command, whose run may have set keys inside the group too).
    started = started_with(run_dir)
    changed = changed_overrides(cfg, saved, [o for o in overrides if o not in started])
    if changed:
        raise ResumeError(
            f"resume={run_dir} runs the configuration it was started with: {', '.join(changed)} would "
            f"change it; only {', '.join(SAFE_ON_RESUME[:-1])} may be given with resume="
        )
    given = {o.split("=", 1)[0].lstrip("+") for o in overrides}
    done = int(state["counters"]["episodes"])
    closed = state.get(
        "closed", done >= state["config"]["episodes"]
    )  # checkpoints from before the closed flag
    if "episodes" in given:
        if cfg.episodes < done:  # N = done ends an unfinished run there; a finished one needs more
            need = f"N > {done} extends it" if closed else f"N >= {done} continues it ({done}: ends it there)"
            raise ResumeError(
                f"episodes={cfg.episodes}: run {run_dir} has already trained {done} episodes; "
                f"resume={run_dir} episodes=N with {need}"
            )
        saved.episodes = cfg.episodes
    if "device" in given:
        saved.device = cfg.device
    saved.resume, saved.run_dir = str(run_dir), str(run_dir)
    saved.progress, saved.verbose = cfg.progress, cfg.verbose
    saved.stop_after_batches = cfg.stop_after_batches
    return ResumePlan(run_dir, saved, done, bool(closed) and done >= saved.episodes, state)
