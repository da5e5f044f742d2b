"""Sweeps through the real CLI: parallel jobs share one sqlite MLflow store and each logs one complete run.

Jobs run with the working directory in a temporary folder, so their default run directories (relative
paths) stay out of the repository; MLflow's artifacts go next to the store, in the same folder.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from mlflow.tracking import MlflowClient

from magaisil.train import CONF_DIR

REPO = Path(CONF_DIR).parent
TINY = [
    "num_envs=4",
    "rollout_steps=16",
    "episodes=4",
    "torch_threads=1",
    "progress=false",
    "plot_every=0",
    "task.goal=[40.0,0.0]",
    "algo.discriminator.batch_size=64",
    "algo.pool_capacity=40",
    "algo.bc_warmstart_steps=0",
    "algo.bc_on_swap_steps=0",
]
EPISODE_METRICS = (
    "eval_return.leader_0",
    "eval_return.follower_0",
    "episode.length",
    "episode.success",
)


def env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(REPO)}


def sweep(tmp: Path, empty_db: Path, *launcher: str) -> subprocess.CompletedProcess:
    shutil.copy(empty_db, tmp / "mlflow.db")
    cmd = [
        sys.executable,
        "-m",
        "magaisil.train",
        "--multirun",
        *launcher,
        "seed=0,1",
        *TINY,
        f"mlflow.tracking_uri=sqlite:///{tmp}/mlflow.db",
        f"hydra.sweep.dir={tmp}/sweep",
    ]
    proc = subprocess.run(cmd, cwd=tmp, env=env(), capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return proc


def check_two_complete_runs(tmp: Path) -> None:
    c = MlflowClient(f"sqlite:///{tmp}/mlflow.db")
    runs = c.search_runs([c.get_experiment_by_name("task1").experiment_id])
    assert len(runs) == 2
    assert sorted(r.data.params["seed"] for r in runs) == ["0", "1"]
    # named by the run dir below outputs/: a sweep's jobs, the main run and a batch's seeds never share a name
    assert sorted(r.info.run_name for r in runs) == [
        "runs/task1/magaisil-suboptimal/seed0",
        "runs/task1/magaisil-suboptimal/seed1",
    ]
    for r in runs:
        assert r.info.status == "FINISHED"
        run_dir = Path(r.data.tags["run_dir"])
        seed = r.data.params["seed"]
        assert run_dir == tmp / "outputs" / "runs" / "task1" / "magaisil-suboptimal" / f"seed{seed}"
        assert (run_dir / "checkpoint.pt").is_file()
        lengths = c.get_metric_history(r.info.run_id, "episode.length")
        n = len(lengths)
        assert n >= 4
        ends = sorted(m.step for m in lengths)  # each episode at the frame it ended, once
        assert len(set(ends)) == n
        for metric in EPISODE_METRICS:
            steps = sorted(m.step for m in c.get_metric_history(r.info.run_id, metric))
            assert steps == ends, metric
        assert "ppo.updates" in r.data.metrics and "judge.accepted" in r.data.metrics
        job = tmp / "sweep" / "task1" / "magaisil-suboptimal" / f"seed{seed}"
        assert (job / ".hydra" / "config.yaml").is_file()
    assert (tmp / "sweep" / "multirun.yaml").is_file()
    assert len(list((tmp / "mlartifacts" / "task1").glob("*/artifacts/checkpoint/checkpoint.pt"))) == 2


def test_joblib_sweep_runs_two_jobs_in_parallel(tmp_path: Path, empty_db: Path) -> None:
    proc = sweep(tmp_path, empty_db, "hydra/launcher=joblib", "hydra.launcher.n_jobs=2")
    assert "Joblib.Parallel(n_jobs=2" in proc.stdout + proc.stderr
    check_two_complete_runs(tmp_path)
    # the sweep ends with the command that reports it
    assert proc.stderr.strip().splitlines()[-1] == f"report: python -m magaisil.report {tmp_path}/sweep"


@pytest.mark.slow
@pytest.mark.skipif(
    os.environ.get("MAGAISIL_SLOW_TESTS") != "1",
    reason="slow (40-110 s on 2 cores): set MAGAISIL_SLOW_TESTS=1 to run it",
)
def test_submitit_local_sweep(tmp_path: Path, empty_db: Path) -> None:
    """conf/hydra/launcher/local.yaml: submitit's job submission path, executed on this machine.

    Slow because submitit starts each job as a fresh interpreter that imports torch, torchrl and MLflow
    again (~15-25 s each on this 2-core machine, more under load), on top of the parent's own start-up;
    the joblib test above already covers parallel jobs sharing the store.
    """
    proc = sweep(tmp_path, empty_db, "hydra/launcher=local")
    assert "Submitit 'local' sweep output dir" in proc.stdout + proc.stderr
    check_two_complete_runs(tmp_path)
    assert len(list((tmp_path / "sweep" / ".submitit").glob("*/*_result.pkl"))) == 2


def test_a_sweep_with_the_recommended_run_dir_runs_and_reports(tmp_path: Path, empty_db: Path) -> None:
    """The override a refused sweep recommends, ``run_dir='${hydra:runtime.output_dir}'``: the callback
    checks it without a warning, each job runs in its job dir, and the report the sweep names reads the jobs
    back (their saved overrides and config hold the ``${hydra:...}`` interpolation) with no run missing."""
    from magaisil.report.cli import report

    shutil.copy(empty_db, tmp_path / "mlflow.db")
    cmd = [
        sys.executable,
        "-m",
        "magaisil.train",
        "--multirun",
        "algo=magaisil,magail",
        "seed=0",
        *[a for a in TINY if not a.startswith(("algo.pool", "algo.bc"))],  # MAGAIL has no pool, no BC
        "run_dir='${hydra:runtime.output_dir}'",
        f"mlflow.tracking_uri=sqlite:///{tmp_path}/mlflow.db",
        f"hydra.sweep.dir={tmp_path}/sweep",
    ]
    proc = subprocess.run(cmd, cwd=tmp_path, env=env(), capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "Warning" not in proc.stderr, proc.stderr[-4000:]
    last = proc.stderr.strip().splitlines()[-1]
    assert last == f"report: python -m magaisil.report {tmp_path}/sweep"
    jobs = {
        label: tmp_path / "sweep" / "task1" / label / "seed0"
        for label in ("magaisil-suboptimal", "magail-suboptimal")
    }
    for job in jobs.values():  # the job dir is the run dir: nothing under outputs/runs
        assert (job / "checkpoint.pt").is_file() and (job / ".hydra" / "config.yaml").is_file()
    assert not (tmp_path / "outputs" / "runs").exists()

    path = report(Path(last.split()[-1]), tmp_path / "report", eval_episodes=1, tasks=("task1",))
    text = path.read_text()
    assert f"Sweep `{tmp_path}/sweep`, 2 finished runs, 0 missing" in text
    for label in jobs:
        assert f"| `{label}` | Task I | 1 |" in text


def test_two_jobs_create_a_fresh_store_safely(tmp_path: Path) -> None:
    """Two processes open a Tracker on a store that does not exist yet, at the same moment: the schema is
    created under the store's file lock (MlflowClient's constructor creates it), so neither sees a
    half-made one ("table ... already exists", "duplicate column name")."""
    script = textwrap.dedent(f"""
        import pathlib, sys, time
        from magaisil.training.tracking import Tracker
        pathlib.Path("{tmp_path}/ready" + sys.argv[1]).touch()  # both imported mlflow: start together
        while len(list(pathlib.Path("{tmp_path}").glob("ready*"))) < 2:
            time.sleep(0.01)
        Tracker("sqlite:///{tmp_path}/mlflow.db", "race", "job" + sys.argv[1], artifact_root="{tmp_path}/art")
    """)
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", script, str(i)],
            cwd=tmp_path,
            env=env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    errors = [p.communicate(timeout=300)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], "\n".join(e[-1500:] for e in errors)
    c = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    assert len(c.search_runs([c.get_experiment_by_name("race").experiment_id])) == 2


@pytest.mark.parametrize(
    ("launcher", "target", "values"),
    [
        ("parallel", "joblib_launcher.JoblibLauncher", {"n_jobs": 2}),
        (
            "local",
            "submitit_launcher.LocalLauncher",
            {"timeout_min": 60, "cpus_per_task": 1, "mem_gb": 4, "gpus_per_node": 0},
        ),
        (
            "slurm",
            "submitit_launcher.SlurmLauncher",
            {
                "partition": None,
                "timeout_min": 120,
                "cpus_per_task": 2,
                "mem_gb": 8,
                "gpus_per_node": 0,
                "max_num_timeout": 3,  # submitit requeues a preempted or timed-out job, which resumes
                "signal_delay_s": 120,
            },
        ),
    ],
)
def test_launcher_configs_extend_the_plugins(launcher: str, target: str, values: dict) -> None:
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("train", overrides=[f"hydra/launcher={launcher}"], return_hydra_config=True)
    node = cfg.hydra.launcher
    assert node._target_ == f"hydra_plugins.hydra_{target.split('.')[0]}.{target}"
    assert {k: node[k] for k in values} == values
    if launcher != "parallel":  # the plugin's own fields are all still there, overridable from the CLI
        assert node.submitit_folder.endswith("/.submitit/%j") and node.tasks_per_node == 1
