"""The sweep's jobs: which there should be (Hydra's ``multirun.yaml``) and what each started one was."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from magaisil.rundir import batch_seeds, raw_overrides, sweeper_arguments


@dataclass
class Job:
    """One job of the sweep, as Hydra recorded it; ``job_dir`` is None for a job that never started."""

    overrides: tuple[str, ...]
    job_dir: Path | None = None
    algo: str | None = None
    demos: str | None = None
    seed: int | None = None
    run_dir: Path | None = None
    experiment: str | None = None
    tracking_uri: str | None = None
    label: str | None = None  # the report's row; <algo>-<demos> for runs older than the config field
    trainer: dict | None = None  # the job's trainer config (the workload study reads budget, selector)

    @property
    def key(self) -> str:
        return self.label or f"{self.algo}-{self.demos}"

    @property
    def name(self) -> str:
        if self.algo is None:
            return " ".join(self.overrides)
        return f"{self.key} seed {self.seed}"


def planned_overrides(sweep_dir: Path) -> list[tuple[str, ...]] | None:
    """Every job's overrides, expanded from ``multirun.yaml`` the way Hydra's basic sweeper did it.

    None when the sweep used another sweeper (or left no ``multirun.yaml``): then only the jobs that
    started, having a directory, are known.
    """
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    path = sweep_dir / "multirun.yaml"
    if not path.is_file():
        return None
    hydra = OmegaConf.load(path).hydra
    if not str(OmegaConf.select(hydra, "sweeper._target_", default="")).endswith("BasicSweeper"):
        return None
    arguments = sweeper_arguments(hydra.sweeper) + raw_overrides(hydra.overrides.task)
    parsed = OverridesParser.create().parse_overrides(arguments)
    return [tuple(job) for job in BasicSweeper.split_arguments(parsed, None)[0]]


def sqlite_absolute(uri: str, cwd: Path) -> str:
    """A relative sqlite URI as the job saw it: relative to the job's working directory (as the Tracker)."""
    if uri.startswith("sqlite:///") and not uri.startswith("sqlite:////"):
        return f"sqlite:///{(cwd / uri.removeprefix('sqlite:///')).resolve()}"
    return uri


def job_from_dir(job_dir: Path) -> Job:
    """A started job from its ``.hydra/`` files (a seed batch: its first seed; see :func:`jobs_from_dir`)."""
    return jobs_from_dir(job_dir)[0]


def jobs_from_dir(job_dir: Path) -> list[Job]:
    """A started job from its ``.hydra/`` files: its choices and, per seed it trained (``seeds``, else
    ``seed``), the run_dir its MLflow run is tagged with, resolved as the job resolved it
    (:func:`magaisil.training.seedrun.seed_configs`: ``/seed<k>`` below a run_dir that has no seed in it)."""
    hydra_dir = job_dir / ".hydra"
    cfg = OmegaConf.load(hydra_dir / "config.yaml")
    hydra_cfg = OmegaConf.load(hydra_dir / "hydra.yaml")
    overrides = OmegaConf.load(hydra_dir / "overrides.yaml")
    cwd = Path(OmegaConf.select(hydra_cfg, "hydra.runtime.cwd", default=str(job_dir)))
    output_dir = Path(OmegaConf.select(hydra_cfg, "hydra.runtime.output_dir", default=str(job_dir)))
    # ${hydra:...} is a resolver only a running Hydra app has; with the job's hydra.yaml merged in, the same
    # value is an ordinary interpolation (e.g. conf/experiment/paper.yaml's run_dir, the job directory).
    merged = OmegaConf.merge(cfg, hydra_cfg)
    raw = str(OmegaConf.to_container(cfg, resolve=False)["run_dir"])
    merged.run_dir = raw.replace("${hydra:", "${hydra.")
    seeds = batch_seeds(cfg)
    run_dirs = []
    for seed in seeds:
        merged.seed = seed
        try:
            run_dir = Path(str(merged.run_dir))
        except OmegaConfBaseException:  # an interpolation these files cannot resolve: the job directory
            run_dir = output_dir
        run_dirs.append((run_dir if run_dir.is_absolute() else cwd / run_dir).resolve())
    if len(set(run_dirs)) < len(run_dirs):
        run_dirs = [d / f"seed{seed}" for d, seed in zip(run_dirs, seeds)]
    common = dict(
        overrides=tuple(raw_overrides(overrides)),
        job_dir=job_dir,
        algo=str(cfg.algo.name),
        demos=str(cfg.demos.name),
        experiment=str(OmegaConf.select(merged, "mlflow.experiment") or merged.task.name),
        tracking_uri=sqlite_absolute(str(merged.mlflow.tracking_uri), cwd),
        label=_label(merged),
        trainer=OmegaConf.to_container(cfg.trainer, resolve=True) if "trainer" in cfg else None,
    )
    return [Job(seed=seed, run_dir=d, **common) for seed, d in zip(seeds, run_dirs)]


def find_jobs(sweep_dir: Path) -> list[Job]:
    """The started jobs (a ``.hydra/config.yaml`` below the sweep dir) and planned ones that never started."""
    jobs = [j for p in sorted(sweep_dir.rglob(".hydra/config.yaml")) for j in jobs_from_dir(p.parent.parent)]
    planned = planned_overrides(sweep_dir)
    started = {frozenset(j.overrides) for j in jobs}
    jobs += [Job(overrides=o) for o in planned or [] if frozenset(o) not in started]
    return jobs


def _label(cfg) -> str:
    """The job's ``label`` (resolved as the job did), or ``<algo>-<demos>`` for a job from before it."""
    try:
        value = OmegaConf.select(cfg, "label", default=None)
    except OmegaConfBaseException:
        value = None
    return str(value) if value else f"{cfg.algo.name}-{cfg.demos.name}"
