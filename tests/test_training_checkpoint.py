"""magaisil.training.checkpoint: the atomic write, the file names the run-directory checks read, and what a
load returns (missing, damaged and old-format files: tests/test_training_loop.py, section (c))."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import torch

from magaisil.training.checkpoint import (
    CHECKPOINT_FILES,
    CHECKPOINT_NAME,
    FORMAT_VERSION,
    TMP_SUFFIX,
    CheckpointError,
    load_checkpoint,
    save_checkpoint,
)


def test_a_save_is_renamed_into_place_and_records_its_format(tmp_path: Path) -> None:
    """Written as checkpoint.pt.tmp, then renamed: no temporary file is left, the version is stored."""
    run_dir = tmp_path / "runs" / "a"  # made on save
    path = save_checkpoint(run_dir / CHECKPOINT_NAME, {"step": 3, "weights": torch.arange(4.0)})
    assert path == run_dir / "checkpoint.pt" and sorted(p.name for p in run_dir.iterdir()) == [
        "checkpoint.pt"
    ]
    raw = torch.load(path, weights_only=False)
    assert raw["format_version"] == FORMAT_VERSION == 3 and raw["step"] == 3
    state = load_checkpoint(run_dir)  # a run directory reads its checkpoint.pt
    assert state["step"] == 3 and state["weights"].tolist() == [0.0, 1.0, 2.0, 3.0]


def test_a_torn_temporary_file_leaves_the_previous_checkpoint_intact(tmp_path: Path) -> None:
    """A crash mid-write leaves checkpoint.pt.tmp beside the last good checkpoint: that one still loads,
    and the next save replaces the temporary file."""
    save_checkpoint(tmp_path / CHECKPOINT_NAME, {"step": 1})
    torn = tmp_path / (CHECKPOINT_NAME + TMP_SUFFIX)
    torn.write_bytes(b"\x80\x02torn")
    assert load_checkpoint(tmp_path)["step"] == 1
    save_checkpoint(tmp_path / CHECKPOINT_NAME, {"step": 2})
    assert not torn.exists() and load_checkpoint(tmp_path)["step"] == 2


def test_the_file_names_are_named_without_importing_torch() -> None:
    """rundir, resume and Hydra's callbacks read both names cheaply: importing the module loads no torch."""
    assert CHECKPOINT_FILES == ("checkpoint.pt", "checkpoint.pt.tmp")
    code = "import sys, magaisil.training.checkpoint; print('torch' in sys.modules)"
    repo = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], cwd=repo, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_a_missing_file_names_the_path_it_looked_for(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match=f"no checkpoint at {tmp_path / 'gone.pt'}"):
        load_checkpoint(tmp_path / "gone.pt")


def test_a_save_that_fails_half_way_leaves_the_previous_checkpoint_loadable(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """torch.save writes part of the file and fails (a full disk): the previous checkpoint still loads as
    it was, and the next save succeeds. Writing straight to checkpoint.pt would have torn it."""
    import io

    save_checkpoint(tmp_path / CHECKPOINT_NAME, {"step": 1, "weights": torch.arange(3.0)})
    real_save = torch.save

    def half_then_fail(obj, f, *args, **kwargs):
        buf = io.BytesIO()
        real_save(obj, buf)
        Path(f).write_bytes(buf.getvalue()[: len(buf.getvalue()) // 2])
        raise OSError("No space left on device")

    monkeypatch.setattr(torch, "save", half_then_fail)
    with pytest.raises(OSError, match="No space left"):
        save_checkpoint(tmp_path / CHECKPOINT_NAME, {"step": 2, "weights": torch.arange(3.0) + 1})
    state = load_checkpoint(tmp_path)
    assert state["step"] == 1 and state["weights"].tolist() == [0.0, 1.0, 2.0]
    monkeypatch.setattr(torch, "save", real_save)
    save_checkpoint(tmp_path / CHECKPOINT_NAME, {"step": 2})
    assert load_checkpoint(tmp_path)["step"] == 2 and sorted(p.name for p in tmp_path.iterdir()) == [
        CHECKPOINT_NAME
    ]
