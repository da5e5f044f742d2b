"""The paper's report (magaisil/report.py) on a tiny sweep trained for real through the CLI.

The sweep is conf/experiment/paper.yaml cut down to two of its pairs (MAGAISIL-suboptimal, MAGAIL-optimal),
two seeds and six episodes, with the basic launcher; it runs with the working directory in a temporary
folder so its MLflow store and artifacts stay out of the repository.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from mlflow.tracking import MlflowClient
from omegaconf import OmegaConf

from magaisil.report import (
    Summary,
    close_or_better,
    demo_levels,
    find_jobs,
    first_reached,
    job_from_dir,
    load_runs,
    main,
    planned_overrides,
    report,
    stack_curves,
    summarize,
    surpasses,
)
from magaisil.train import CONF_DIR
from magaisil.training.checkpoint import load_checkpoint

REPO = Path(CONF_DIR).parent
PNG = b"\x89PNG\r\n\x1a\n"
TINY = [
    "episodes=6",
    "num_envs=2",
    "rollout_steps=24",
    "algo.bc_warmstart_steps=10",
    "algo.bc_batch_size=64",
    "plot_every=0",
    "task.goal=[40.0,0.0]",
    "algo.discriminator.batch_size=64",
    "algo.pool_capacity=40",
]
PAIRS = ("magaisil_suboptimal", "magail_optimal")
TASK_FIGURES = (
    "trajectories.png",
    "wall_distance_leader_0.png",
    "wall_distance_follower_0.png",
    "leader_distance_follower_0.png",
    "heading_deviation_follower_0.png",
)
ROW = re.compile(r"^\| (MAGAISIL-suboptimal|MAGAIL-optimal) \| (Task I|Task II|Task III) \| (\d+) \|", re.M)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The preset as `make experiment` runs it (no --multirun: the preset sets hydra.mode), made tiny."""
    root = tmp_path_factory.mktemp("paper")
    cmd = [
        sys.executable,
        "-m",
        "magaisil.train",
        "+experiment=paper",
        "hydra/launcher=basic",
        f"+combo={','.join(PAIRS)}",
        "seed=0,1",
        *TINY,
        f"mlflow.tracking_uri=sqlite:///{root}/mlflow.db",
        f"hydra.sweep.dir={root}/sweep",
    ]
    proc = subprocess.run(
        cmd,
        cwd=root,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    return root


@pytest.fixture(scope="module")
def report_md(sweep: Path) -> Path:
    path = main([str(sweep / "sweep"), "--eval-episodes", "1", "--out", str(sweep / "report")])
    assert path == sweep / "report" / "report.md"
    return path


def test_paper_preset_is_six_pairs_times_three_seeds(tmp_path: Path) -> None:
    """The sweep Hydra would expand from the preset, each job composed: 18 jobs, the paper's 6 pairs."""
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("train", overrides=["+experiment=paper"], return_hydra_config=True)
        OmegaConf.save(cfg, tmp_path / "multirun.yaml")
        jobs = [compose("train", overrides=list(o)) for o in planned_overrides(tmp_path)]
        full = compose("train", overrides=["+experiment=paper_full"], return_hydra_config=True)
    assert cfg.hydra.launcher.n_jobs == 2 and cfg.hydra.sweep.dir == "outputs/sweeps/paper"
    assert sorted((j.algo.name, j.demos.name, j.seed) for j in jobs) == sorted(
        (a, d, s)
        for a, d in [
            ("magaisil", "suboptimal"),
            ("magail", "suboptimal"),
            ("magail", "optimal"),
            ("gasil", "suboptimal"),
            ("bc", "suboptimal"),
            ("ippo", "suboptimal"),
        ]
        for s in (0, 1, 2)
    )
    assert {(j.episodes, j.torch_threads, j.task.name, j.mlflow.experiment) for j in jobs} == {
        (800, 1, "task1", "paper-task1")
    }
    assert {j.algo.reward for j in jobs if j.algo.name == "ippo"} == {"eval"}
    assert (full.episodes, full.mlflow.experiment, full.hydra.sweep.dir) == (
        1000,
        "paper-task1-full",
        "outputs/sweeps/paper_full",
    )


def test_confidence_interval_on_known_numbers() -> None:
    """Student-t, 95%: [1, 2, 3] -> 2 ± 4.3027 / sqrt(3); [1, 2, 3, 4] -> 2.5 ± 3.1824 * 1.2910 / 2."""
    s = summarize([1.0, 2.0, 3.0])
    assert (s.mean, s.n) == (2.0, 3) and s.half == pytest.approx(2.4841377, abs=1e-6)
    assert (s.low, s.high) == pytest.approx((2.0 - 2.4841377, 2.0 + 2.4841377), abs=1e-6)
    s = summarize([1.0, 2.0, 3.0, 4.0])
    assert s.mean == 2.5 and s.half == pytest.approx(2.0542603, abs=1e-6)
    s = summarize([148.7])
    assert (s.mean, s.half, s.n) == (148.7, 0.0, 1)


def test_stacked_curves_pad_or_cut_at_the_shortest_seed() -> None:
    """Seeds run slightly different episode counts; the figures stop where the shortest seed stops."""
    curves = [np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0])]
    np.testing.assert_array_equal(stack_curves(curves), [[1.0, 2.0, 3.0], [4.0, 5.0, np.nan]])
    np.testing.assert_array_equal(stack_curves(curves, shortest=True), [[1.0, 2.0], [4.0, 5.0]])


def test_thresholds_on_known_numbers() -> None:
    level = 148.7
    assert surpasses(Summary(160.2, 157.1, 163.3, 3), level) == "yes"
    assert surpasses(Summary(150.0, 140.0, 160.0, 3), level) == "inconclusive"
    assert surpasses(Summary(140.0, 139.0, 141.0, 3), level) == "no"
    opt = Summary(170.0, 168.0, 172.0, 3)
    assert close_or_better(Summary(171.0, 170.5, 171.5, 3), opt) == "yes (better)"
    assert close_or_better(Summary(162.0, 161.5, 162.5, 3), opt) == "yes (within 5%)"  # 8 <= 8.5
    assert close_or_better(Summary(150.0, 130.0, 168.0, 3), opt) == "yes (CIs overlap)"
    assert close_or_better(Summary(150.0, 149.0, 151.0, 3), opt) == "no"
    # The 20-episode moving average of 0, 10, 20, ... at episode k <= 20 is 5 (k - 1): 50 at k = 11.
    curves = np.array([np.arange(40) * 10.0, np.arange(40) * 10.0])
    assert first_reached(curves, 50.0) == 11
    assert first_reached(curves, 1e9) is None


def test_report_writes_every_figure_and_row(sweep: Path, report_md: Path) -> None:
    out = report_md.parent
    figures = [out / f"learning_curve_{p}{g}.png" for p in ("", "all_") for g in ("leader", "follower")]
    figures += [out / t / f for t in ("task1", "task2", "task3") for f in TASK_FIGURES]
    for path in figures:
        assert path.read_bytes()[:8] == PNG, path
    text = report_md.read_text()
    rows = ROW.findall(text)
    assert sorted(rows) == sorted(
        (a, t, "2")
        for a in ("MAGAISIL-suboptimal", "MAGAIL-optimal")
        for t in ("Task I", "Task II", "Task III")
    )
    claims = [line for line in text.splitlines() if line.startswith("- **Claim")]
    assert [c[: len("- **Claim 1")] for c in claims] == [f"- **Claim {i}" for i in (1, 2, 3, 4)]
    for i in (0, 1, 3):
        assert re.search(r"Verdict: \*\*(yes|no|inconclusive)\*\*\.$", claims[i]), claims[i]
    assert "Not judged: no evaluated run of MAGAIL-suboptimal" in claims[2]
    assert "## Missing runs\n\nNone." in text
    for path in figures:
        assert f"({path.relative_to(out).as_posix()})" in text
    levels = demo_levels("task1")
    for demos in ("optimal", "suboptimal"):
        assert f"| {demos} | {levels[demos]['leader']:.1f} | {levels[demos]['follower']:.1f} |" in text


def test_curves_are_read_back_from_mlflow(sweep: Path, tmp_path: Path) -> None:
    """The report's learning curves equal each run's own history in its checkpoint, episode by episode."""
    runs, missing = load_runs(find_jobs(sweep / "sweep"), tmp_path)
    assert missing == [] and len(runs) == 4
    for run in runs:
        assert run.checkpoint_source == "artifact" and run.job.run_dir == run.job.job_dir.resolve()
        history = load_checkpoint(run.checkpoint)["history"]
        for agent in ("leader_0", "follower_0"):
            np.testing.assert_allclose(run.curves[agent], history[f"eval_return/{agent}"], rtol=1e-6)
        assert len(run.curves["leader_0"]) >= 6 and run.wall_s > 0


def test_a_missing_or_unfinished_run_is_reported(sweep: Path, tmp_path: Path) -> None:
    """A deleted run and a FAILED one are listed as missing, and the table counts only the seeds left.

    Task I only (the full report's path, with fewer evaluations): the other tasks add nothing here.
    """
    shutil.copy(sweep / "mlflow.db", tmp_path / "mlflow.db")
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    client = MlflowClient(uri)
    exp = client.get_experiment_by_name("paper-task1")
    by_dir = {r.data.tags["run_dir"]: r.info.run_id for r in client.search_runs([exp.experiment_id])}
    deleted = sweep / "sweep" / "task1" / "magail-optimal" / "seed1"
    failed = sweep / "sweep" / "task1" / "magaisil-suboptimal" / "seed0"
    client.delete_run(by_dir[str(deleted.resolve())])
    client.set_terminated(by_dir[str(failed.resolve())], "FAILED")
    text = report(
        sweep / "sweep", tmp_path / "report", eval_episodes=1, tracking_uri=uri, tasks=("task1",)
    ).read_text()
    section = text.split("## Missing runs")[1].split("##")[0]
    assert re.search(r"- MAGAIL-optimal seed 1 \(.*seed1\): no MLflow run tagged run_dir=", section)
    assert re.search(
        r"- MAGAISIL-suboptimal seed 0 \(.*seed0\): MLflow run \w+ is FAILED, not FINISHED", section
    )
    assert "2 finished runs, 2 missing" in text
    assert sorted(ROW.findall(text)) == [
        ("MAGAIL-optimal", "Task I", "1"),
        ("MAGAISIL-suboptimal", "Task I", "1"),
    ]


def test_a_job_that_never_started_is_listed(sweep: Path, tmp_path: Path) -> None:
    """multirun.yaml plans 4 jobs; with one job directory gone, that job is missing, not forgotten."""
    copy = tmp_path / "sweep"
    shutil.copytree(sweep / "sweep", copy, ignore=shutil.ignore_patterns("*.pt"))
    shutil.rmtree(copy / "task1" / "magail-optimal" / "seed0")
    jobs = find_jobs(copy)
    assert len(jobs) == 4
    gone = [j for j in jobs if j.job_dir is None]
    assert len(gone) == 1 and {"+combo=magail_optimal", "seed=0"} <= set(gone[0].overrides)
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
