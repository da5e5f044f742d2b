"""magaisil.report.jobs: the sweep a preset plans, the jobs found in a sweep (one that never started
included) and a job's run dir and MLflow store resolved as its Trainer tagged them."""

from __future__ import annotations

import shutil
from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from magaisil.report import find_jobs, job_from_dir, load_runs, planned_overrides
from magaisil.report.labels import TITLES
from magaisil.train import CONF_DIR


def test_paper_preset_is_twelve_rows_of_ten_seeds(tmp_path: Path) -> None:
    """The sweep Hydra would expand from the preset, each job composed: 12 jobs, the paper experiment's rows,
    each a batch of 10 seeds."""
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("train", overrides=["+experiment=paper"], return_hydra_config=True)
        OmegaConf.save(cfg, tmp_path / "multirun.yaml")
        jobs = [compose("train", overrides=list(o)) for o in planned_overrides(tmp_path)]
        full = compose("train", overrides=["+experiment=paper_full"], return_hydra_config=True)
    assert cfg.hydra.launcher.n_jobs == 2 and cfg.hydra.sweep.dir == "outputs/sweeps/paper"
    rows = {
        "magaisil-suboptimal": ("magaisil", "suboptimal"),
        "magail-suboptimal": ("magail", "suboptimal"),
        "magail-optimal": ("magail", "optimal"),
        "magaisil_bc_assist-suboptimal": ("magaisil", "suboptimal"),
        "magaisil_bc_warmstart-suboptimal": ("magaisil", "suboptimal"),
        "filtered_bc-suboptimal": ("filtered_bc", "suboptimal"),
        "gasil-suboptimal": ("gasil", "suboptimal"),
        "bc-suboptimal": ("bc", "suboptimal"),
        "ippo-suboptimal": ("ippo", "suboptimal"),
        "magaisil-suboptimal-eps0.1": ("magaisil", "suboptimal"),
        "magaisil-suboptimal-eps0.25": ("magaisil", "suboptimal"),
        "magaisil-suboptimal-stochastic": ("magaisil", "suboptimal"),
    }
    assert sorted((j.label, j.algo.name, j.demos.name, tuple(j.seeds)) for j in jobs) == sorted(
        (label, a, d, tuple(range(10))) for label, (a, d) in rows.items()
    )
    assert OmegaConf.to_container(cfg.hydra.sweep, resolve=False)["subdir"] == "${task.name}/${label}"
    assert set(rows) <= set(TITLES)  # every row of the experiment has a title in the report
    assert {(j.episodes, j.torch_threads, j.task.name, j.mlflow.experiment) for j in jobs} == {
        (1000, 1, "task1", "paper-task1")
    }
    faithful = [j for j in jobs if j.label in ("magaisil-suboptimal", "magail-optimal", "magail-suboptimal")]
    assert {(j.algo.bc_warmstart_steps, j.algo.bc_on_swap_steps) for j in faithful} == {(0, 0)}
    assert {j.trainer.epsilon for j in jobs if j.label == "magaisil-suboptimal-eps0.25"} == {0.25}
    assert (full.episodes, full.mlflow.experiment, full.hydra.sweep.dir) == (
        1500,
        "paper-task1-full",
        "outputs/sweeps/paper_full",
    )


def test_a_job_that_never_started_is_listed(paper_sweep: Path, tmp_path: Path) -> None:
    """multirun.yaml plans 2 jobs of 2 seeds; with one job directory gone, that job is missing, not
    forgotten (the other job's two seeds are its runs)."""
    copy = tmp_path / "sweep"
    shutil.copytree(paper_sweep / "sweep", copy, ignore=shutil.ignore_patterns("*.pt"))
    shutil.rmtree(copy / "task1" / "magail-optimal")
    jobs = find_jobs(copy)
    assert len(jobs) == 3 and sorted(j.seed for j in jobs if j.job_dir) == [0, 1]
    gone = [j for j in jobs if j.job_dir is None]
    assert len(gone) == 1 and {"+combo=magail_optimal", "seeds=[0,1]"} <= set(gone[0].overrides)
    runs, missing = load_runs(gone, tmp_path / "ckpt")
    assert runs == [] and missing[0].reason == "never started: no job directory in the sweep"


def test_relative_run_dir_and_store_resolve_against_the_jobs_cwd(tmp_path: Path) -> None:
    """A job of a plain sweep (default run_dir, relative sqlite store) is keyed as its Trainer tagged it."""
    hydra_dir = tmp_path / "job" / ".hydra"
    hydra_dir.mkdir(parents=True)
    OmegaConf.save(
        OmegaConf.create(
            {
                "task": {"name": "task1"},
                "algo": {"name": "bc"},
                "demos": {"name": "suboptimal"},
                "seed": 3,
                "run_dir": "outputs/runs/${task.name}/${algo.name}-${demos.name}/seed${seed}",
                "mlflow": {"tracking_uri": "sqlite:///outputs/mlflow.db", "experiment": None},
            }
        ),
        hydra_dir / "config.yaml",
    )
    cwd = tmp_path / "cwd"
    OmegaConf.save(
        OmegaConf.create({"hydra": {"runtime": {"cwd": str(cwd), "output_dir": str(tmp_path / "job")}}}),
        hydra_dir / "hydra.yaml",
    )
    OmegaConf.save(OmegaConf.create(["algo=bc", "seed=3"]), hydra_dir / "overrides.yaml")
    job = job_from_dir(tmp_path / "job")
    assert job.run_dir == (cwd / "outputs/runs/task1/bc-suboptimal/seed3").resolve()
    assert job.tracking_uri == f"sqlite:///{(cwd / 'outputs/mlflow.db').resolve()}"
    assert (job.experiment, job.key, job.seed) == ("task1", "bc-suboptimal", 3)
    assert job.overrides == ("algo=bc", "seed=3")
    # A job with the config's label is grouped by it (the default label is <algo>-<demos> as above).
    cfg = OmegaConf.load(hydra_dir / "config.yaml")
    cfg.label = "${algo.name}-${demos.name}-eps0.1"
    OmegaConf.save(cfg, hydra_dir / "config.yaml")
    assert job_from_dir(tmp_path / "job").key == "bc-suboptimal-eps0.1"
