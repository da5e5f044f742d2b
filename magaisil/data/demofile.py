"""The demonstration file format: what :meth:`DemoStore.save` writes and :meth:`DemoStore.load` reads.

Layout: a magic line, the hex sha256 of the payload and a newline, then the payload, a ``torch.save`` of
plain tensors and metadata. The checksum catches truncation and bit rot before anything is unpickled, and
loading uses ``weights_only=True``. Kept apart from the store (:mod:`magaisil.data.demos`), which only
turns its contents into and out of the payload.
"""

from __future__ import annotations

import hashlib
import io
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from magaisil.data.names import DEFAULT_DYNAMICS, record_command

FORMAT_VERSION = 1
MAGIC = b"MAGAISIL-DEMOS\n"
_HEADER = len(MAGIC) + 64 + 1  # magic, hex sha256, newline
METADATA_KEYS = ("task", "expert", "obs_dims", "n_actions", "format_version", "num_episodes", "created")
# Optional metadata and the value a file without it has: the six shipped Nomoto datasets predate "dynamics"
# and "num_followers" (a file without the latter holds as many follower trajectories per leader's as it has
# followers: :func:`formation`).
OPTIONAL_METADATA = {"dynamics": DEFAULT_DYNAMICS, "num_followers": None}


class DemoStoreError(ValueError):
    """A demonstration file or state that cannot be used; the message names the file and the reason."""


def write_demo_file(path: str | Path, payload: Mapping[str, Any]) -> Path:
    """Write ``payload`` atomically (temp file in the same folder, fsync, ``os.replace``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    torch.save(dict(payload), buffer)
    data = buffer.getvalue()
    digest = hashlib.sha256(data).hexdigest().encode("ascii")
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(MAGIC + digest + b"\n" + data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_demo_file(path: str | Path, expect: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The payload of a file written by :func:`write_demo_file`, its header, checksum, format version and
    the metadata values in ``expect`` checked (:class:`DemoStoreError` naming the file otherwise)."""
    path = Path(path)
    if not path.is_file():
        raise DemoStoreError(f"demonstration file {path}: not found")
    raw = path.read_bytes()
    if not raw.startswith(MAGIC) or len(raw) < _HEADER or raw[_HEADER - 1 : _HEADER] != b"\n":
        raise DemoStoreError(f"demonstration file {path}: not a MAGAISIL demonstration file (bad header)")
    payload = raw[_HEADER:]
    if hashlib.sha256(payload).hexdigest().encode("ascii") != raw[len(MAGIC) : _HEADER - 1]:
        raise DemoStoreError(f"demonstration file {path}: checksum mismatch (truncated or damaged file)")
    try:
        state = torch.load(io.BytesIO(payload), map_location="cpu", weights_only=True)
        metadata = state["metadata"]
    except Exception as err:
        raise DemoStoreError(f"demonstration file {path}: unreadable payload ({err})") from err
    version = metadata.get("format_version")
    if version != FORMAT_VERSION:
        raise DemoStoreError(
            f"demonstration file {path}: format_version is {version!r}, this code reads {FORMAT_VERSION}"
        )
    for key, wanted in (expect or {}).items():
        check_expected(path, state, key, wanted)
    return state


def formation(state: Mapping[str, Any]) -> int:
    """How many followers the recorded formation had: the ``num_followers`` metadata, else (a file from
    before the field) the follower trajectories per leader trajectory, each counted by its id."""
    found = state["metadata"].get("num_followers")
    if found is not None:
        return int(found)
    groups = state.get("groups", {})
    ids = {g: len(set(groups[g]["episode"].tolist())) if g in groups else 0 for g in ("leader", "follower")}
    return round(ids["follower"] / ids["leader"]) if ids["leader"] else 0


def check_expected(path: Path, state: Mapping[str, Any], key: str, wanted: Any) -> None:
    """The file's metadata ``key`` is ``wanted`` (a missing optional field has its default value). The
    one check of what a file holds against what a run needs: the vehicle model and the formation each
    refused in one line naming both and the way on."""
    if key not in METADATA_KEYS and key not in OPTIONAL_METADATA:
        raise DemoStoreError(
            f"demonstration file {path}: cannot check unknown field {key!r}; "
            f"fields: {list(METADATA_KEYS) + list(OPTIONAL_METADATA)}"
        )
    metadata = state["metadata"]
    found = formation(state) if key == "num_followers" else metadata.get(key, OPTIONAL_METADATA.get(key))
    if key == "dynamics" and wanted != found:
        raise DemoStoreError(
            f"demonstration file {path} was made with {found} dynamics, this run uses {wanted}; "
            f"set demos.dynamics={found} to train on them anyway (a transfer study)"
        )
    if key == "num_followers" and int(wanted) != found:
        dynamics = metadata.get("dynamics", DEFAULT_DYNAMICS)
        command = record_command(metadata.get("task"), metadata.get("expert"), dynamics, wanted)
        raise DemoStoreError(
            f"demonstration file {path} holds a formation of {found} follower(s), this run has {wanted}: "
            f"`{command}` records theirs"
        )
    if _plain(wanted) != found:
        raise DemoStoreError(
            f"demonstration file {path}: {key} mismatch, expected {_plain(wanted)!r}, found {found!r}"
        )


def _plain(value: Any) -> Any:
    """Mappings and sequences (e.g. from a config) as dicts and lists, so they compare to stored metadata."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value
