"""overwrite=true is a transaction: the new settings are checked before the old run is touched, the old
run is moved aside and put back, byte for byte, if the new run fails before its first checkpoint, and
dropped once the new run has one (a file a user put beside the run moves into the new run)."""

from __future__ import annotations

import hashlib
import shutil
import subprocess
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient
from test_train_app import TINY, cli, compose_train, tiny_cli_run

from magaisil.rundir import ASIDE, claim_run_dir, drop_aside, restore_aside, set_aside
from magaisil.train import train
from magaisil.training import build
from magaisil.training.checkpoint import CHECKPOINT_NAME, RUN_ID, load_checkpoint


def tree(root: Path) -> dict[str, str]:
    """Every file under ``root`` (relative path -> SHA-256): the run byte for byte."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def asides(root: Path) -> list[str]:
    return [p.name for p in root.iterdir() if ASIDE in p.name]


@pytest.fixture(scope="module")
def old_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished tiny run, made by the command line (``.hydra/`` and ``train.log`` included)."""
    root = tmp_path_factory.mktemp("old")
    tiny_cli_run(root)
    (root / "run" / "notes.txt").write_text("mine")  # a user's file beside the run
    return root


def copy_of(old_run: Path, tmp_path: Path) -> tuple[Path, dict[str, str]]:
    shutil.copytree(old_run / "run", tmp_path / "run")
    shutil.copy(old_run / "mlflow.db", tmp_path / "mlflow.db")
    before = tree(tmp_path / "run")
    assert {CHECKPOINT_NAME, "config.yaml", RUN_ID, "train.log", ".hydra/config.yaml"} <= set(before)
    return tmp_path / "run", before


def run_states(db: Path) -> list[str]:
    c = MlflowClient(f"sqlite:///{db}")
    exp = c.get_experiment_by_name("task1")
    return sorted(r.info.status for r in c.search_runs([exp.experiment_id]))


@pytest.mark.parametrize("bad", ["trainer.epsilon=2", "demos.path={truncated}"])
def test_a_bad_setting_with_overwrite_leaves_the_old_run_byte_for_byte(
    old_run: Path, tmp_path: Path, bad: str
) -> None:
    run, before = copy_of(old_run, tmp_path)
    truncated = tmp_path / "truncated.pt"
    shipped = Path(__file__).resolve().parents[1] / "datasets" / "task1_suboptimal.pt"
    truncated.write_bytes(shipped.read_bytes()[:5000])
    proc = cli(
        "train",
        *TINY,
        "task.goal=[40.0,0.0]",
        f"run_dir={run}",
        f"mlflow.tracking_uri=sqlite:///{tmp_path}/mlflow.db",
        "overwrite=true",
        bad.format(truncated=truncated),
        cwd=tmp_path,
    )
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("magaisil.train: error: "), proc.stderr[-2000:]
    assert ("epsilon" in lines[0]) if "epsilon" in bad else (str(truncated) in lines[0])
    assert tree(run) == before and not asides(tmp_path)
    assert run_states(tmp_path / "mlflow.db") == ["FINISHED"]  # no new MLflow run


def test_a_build_that_fails_after_the_move_restores_the_old_run(
    old_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run, before = copy_of(old_run, tmp_path)
    seen = {}

    def broken_desk(*args, **kwargs):
        seen["aside"] = asides(tmp_path)  # the old run is aside while the new one builds
        seen["new"] = sorted(p.name for p in run.iterdir())
        raise RuntimeError("the judge broke")

    monkeypatch.setattr(build, "open_desk", broken_desk)
    with pytest.raises(RuntimeError, match="the judge broke"):
        train(compose_train(tmp_path, "seed=1", "overwrite=true"))
    assert len(seen["aside"]) == 1 and seen["new"] == ["config.yaml", RUN_ID]
    assert tree(run) == before and not asides(tmp_path)
    # the new run's MLflow run, opened before the desk, ends FAILED, not RUNNING
    assert run_states(tmp_path / "mlflow.db") == ["FAILED", "FINISHED"]


def test_an_overwrite_that_reaches_its_first_checkpoint_replaces_the_old_run(
    old_run: Path, tmp_path: Path
) -> None:
    run, before = copy_of(old_run, tmp_path)
    old_id = (run / RUN_ID).read_text()
    (result,) = train(compose_train(tmp_path, "seed=1", "overwrite=true", "stop_after_batches=1"))
    assert result["status"] == "KILLED" and not asides(tmp_path)
    assert load_checkpoint(run)["config"]["seed"] == 1 and (run / RUN_ID).read_text() != old_id
    assert (run / "notes.txt").read_text() == "mine"  # the user's file moved into the new run
    assert not (run / ".hydra").exists() and not (run / "train.log").exists()  # the old run's went


def test_set_aside_restore_and_drop(tmp_path: Path) -> None:
    run = tmp_path / "a"
    claim_run_dir(run, "seed: 0\n", overwrite=False)
    (run / CHECKPOINT_NAME).write_bytes(b"old checkpoint")
    (run / "notes.txt").write_text("mine")
    before = tree(run)
    assert set_aside(run) is not None and not run.exists()
    claim_run_dir(run, "seed: 1\n", overwrite=True)  # the claim finds the run already aside
    assert sorted(p.name for p in run.iterdir()) == ["config.yaml", RUN_ID]
    assert restore_aside(run) and tree(run) == before and not asides(tmp_path)
    claim_run_dir(run, "seed: 1\n", overwrite=True)
    (run / CHECKPOINT_NAME).write_bytes(b"new checkpoint")
    drop_aside(run)
    assert (run / "notes.txt").read_text() == "mine" and (
        run / CHECKPOINT_NAME
    ).read_bytes() == b"new checkpoint"
    assert (run / "config.yaml").read_text() == "seed: 1\n" and not asides(tmp_path)


def test_an_overwrite_killed_before_its_first_checkpoint_is_settled_by_the_next_claim(tmp_path: Path) -> None:
    """A job killed (no clean-up ran) between the move and its first checkpoint: the next job into that
    directory puts the old run back first, then decides as for any run there (here: refuses)."""
    import os

    from magaisil.rundir import OutputExistsError, aside_path

    run = tmp_path / "a"
    claim_run_dir(run, "seed: 0\n", overwrite=False)
    (run / CHECKPOINT_NAME).write_bytes(b"old checkpoint")
    before = tree(run)
    dead = _finished_pid()
    os.rename(run, aside_path(run, dead))  # what the killed job had done
    run.mkdir()
    (run / "config.yaml").write_text("seed: 1\n")  # its claim, without a checkpoint
    with pytest.raises(OutputExistsError, match="already holds"):
        claim_run_dir(run, "seed: 1\n", overwrite=False)
    assert tree(run) == before and not asides(tmp_path)


def _finished_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def test_a_sweep_job_overwritten_in_its_own_directory_keeps_its_new_hydra_files(tmp_path: Path) -> None:
    """run_dir='${hydra:runtime.output_dir}': Hydra writes the new job's .hydra/ into the old run's
    directory before the job starts; the overwrite keeps them with the new run (the report reads them)."""
    args = [
        "--multirun",
        *TINY,
        "task.goal=[40.0,0.0]",
        "seed=0",
        "run_dir='${hydra:runtime.output_dir}'",
        f"hydra.sweep.dir={tmp_path / 'sweep'}",
        f"mlflow.tracking_uri=sqlite:///{tmp_path}/mlflow.db",
    ]
    assert cli("train", *args, cwd=tmp_path).returncode == 0
    (job,) = [p.parent.parent for p in (tmp_path / "sweep").rglob(".hydra/config.yaml")]
    old_id = (job / RUN_ID).read_text()
    proc = cli("train", *args, "overwrite=true", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (job / RUN_ID).read_text() != old_id and load_checkpoint(job)["closed"] is True
    assert "overwrite=True" in (job / ".hydra" / "overrides.yaml").read_text()  # the new job's
    assert (job / "train.log").stat().st_size > 0 and not asides(job.parent)
