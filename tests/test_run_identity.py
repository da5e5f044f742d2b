"""A run is its directory: a copy of a run dir (``cp -r A B``), a checkpoint copied into another run's
directory, or a checkpoint of another configuration than its directory's config.yaml is refused in one line
by ``resume=``, and the original run's MLflow history stays as it was; a moved directory resumes."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import pytest
import torch
from test_resume import mlflow_points
from test_training_loop import BUDGET, make_cfg, new_root, run

from magaisil.resume import ResumeError
from magaisil.train import train
from magaisil.training.checkpoint import CHECKPOINT_NAME, IDENTITY, RUN_ID, load_checkpoint


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory, empty_db: Path) -> tuple[Path, dict[str, Any]]:
    root = new_root(tmp_path_factory.mktemp("identity"), empty_db)
    return root, run(root, "A")


def resume(root: Path, run_dir: Path, *overrides: str) -> list[dict]:
    cfg = make_cfg(root, run_dir.name, f"resume={run_dir}", *overrides)
    return train(cfg, [f"resume={run_dir}", *overrides])


def test_the_checkpoint_records_its_directory_and_run_id(finished) -> None:
    root, _ = finished
    identity = load_checkpoint(root / "A")[IDENTITY]
    assert identity == {
        "run_id": (root / "A" / RUN_ID).read_text().strip(),
        "dir": str((root / "A").resolve()),
    }


def test_a_copied_run_dir_is_refused_and_the_original_history_is_unchanged(finished) -> None:
    root, a = finished
    shutil.copytree(root / "A", root / "B")
    before = mlflow_points(root, a["mlflow_run_id"])
    with pytest.raises(ResumeError) as err:
        resume(root, root / "B", f"episodes={BUDGET + 12}")
    assert str(err.value) == (
        f"resume={root / 'B'}: a copy of the run in {(root / 'A').resolve()}, which still holds it (same "
        f"{RUN_ID}); both would continue one MLflow run: resume={(root / 'A').resolve()} continues it, "
        f"run_dir={root / 'B'} overwrite=true starts a new run here"
    )
    assert mlflow_points(root, a["mlflow_run_id"]) == before
    assert load_checkpoint(root / "B")["counters"] == load_checkpoint(root / "A")["counters"]


def test_a_checkpoint_copied_into_another_runs_directory_is_refused(finished, tmp_path: Path) -> None:
    root, _ = finished
    other = tmp_path / "C"  # a run of another formation that stopped before its first checkpoint
    shutil.copytree(root / "A", other)
    (other / RUN_ID).write_text("another run\n")
    config = (other / "config.yaml").read_text()
    (other / "config.yaml").write_text(config.replace("num_followers: 1", "num_followers: 2"))
    with pytest.raises(ResumeError, match=rf"its {CHECKPOINT_NAME} is the run claimed in .*A.*differs"):
        resume(root, other)
    (other / RUN_ID).unlink()  # a directory claimed before run ids: the configuration still tells
    (other / CHECKPOINT_NAME).write_bytes((root / "A" / CHECKPOINT_NAME).read_bytes())
    state = load_checkpoint(other)
    state.pop(IDENTITY)
    torch.save(state, other / CHECKPOINT_NAME)
    with pytest.raises(
        ResumeError, match=r"another configuration than its config.yaml .*num_followers: 2 -> 1"
    ):
        resume(root, other)


def test_a_moved_run_dir_resumes_in_its_own_mlflow_run(tmp_path: Path, empty_db: Path) -> None:
    root = new_root(tmp_path, empty_db)
    a = run(root, "A")
    shutil.move(root / "A", root / "M")  # the checkpoint's directory is gone: a move, not a copy
    (result,) = resume(root, root / "M", f"episodes={BUDGET + 4}")
    assert result["status"] == "FINISHED" and result["mlflow_run_id"] == a["mlflow_run_id"]
    assert result["episodes"] >= BUDGET + 4
    assert load_checkpoint(root / "M")[IDENTITY]["dir"] == str((root / "M").resolve())
