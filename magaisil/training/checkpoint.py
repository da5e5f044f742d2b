"""Checkpoint files: one atomic ``torch.save`` per run directory, with a clear error on a bad file.

The file names are here, and torch is imported only to save or load, so that the run-directory checks
(:mod:`magaisil.rundir`, :mod:`magaisil.resume`, Hydra's callbacks) can name the files cheaply.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import torch

CHECKPOINT_NAME = "checkpoint.pt"
# save_checkpoint writes here first and renames: a run directory may hold it after a crash mid-write.
TMP_SUFFIX = ".tmp"
CHECKPOINT_FILES = (CHECKPOINT_NAME, CHECKPOINT_NAME + TMP_SUFFIX)
# The run dir's identity, written once by its exclusive claim (magaisil.rundir.claim_run_dir) and recorded
# in every checkpoint with the directory it was saved in, so that a resume can tell a copied directory
# (``cp -r A B``) or a checkpoint copied into another run's directory from the run itself.
RUN_ID = "run_id"
IDENTITY = "run_dir_identity"

# 2: offer bookkeeping under "desk" (no longer in the algorithm's state), CUDA RNG states under "rng".
# 3: seed batching: networks and optimiser moments in the seed-stacked layout (one seed's slice), every
#    random stream a per-seed generator in the algorithm's state (no global RNG state any more).
FORMAT_VERSION = 3


class CheckpointError(RuntimeError):
    """A checkpoint that is missing, damaged or from another format version."""


def run_identity(run_dir: str | Path) -> dict[str, str] | None:
    """What a checkpoint saved in ``run_dir`` records of it: its claim's run id and its resolved path (None
    for a directory claimed before run ids)."""
    run_dir = Path(run_dir)
    try:
        run_id = (run_dir / RUN_ID).read_text().strip()
    except OSError:
        return None
    return {"run_id": run_id, "dir": str(run_dir.resolve())}


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    """Write to a temporary file and rename it, so a crash mid-write leaves the previous checkpoint intact;
    the run dir's identity (:func:`run_identity`) goes in with the state."""
    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + TMP_SUFFIX)
    torch.save({"format_version": FORMAT_VERSION, **state, IDENTITY: run_identity(path.parent)}, tmp)
    os.replace(tmp, path)
    return path


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """The state saved at ``path`` (a checkpoint file or its run directory), or :class:`CheckpointError`."""
    import torch

    path = Path(path)
    if path.is_dir():
        path = path / CHECKPOINT_NAME
    if not path.exists():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        # Our own file holds optimiser states, RNG states and plain Python containers, not just tensors.
        state = torch.load(path, map_location=map_location, weights_only=False)
    except Exception as err:
        raise CheckpointError(f"checkpoint {path} is damaged or unreadable: {err}") from err
    try:
        found = state["format_version"]
    except (TypeError, KeyError, IndexError):  # not our dict at all, or one without a version
        found = type(state).__name__
    if found != FORMAT_VERSION:
        raise CheckpointError(f"checkpoint {path} has format version {found}, expected {FORMAT_VERSION}")
    return state
