"""Value checks shared by the apps' schemas: each fails in one line naming the field and what it allows.

Kept apart from :mod:`magaisil.config` (the schemas) so that the checks, the closed-schema test of a
``+key`` and the device check can be read, and imported before torch, on their own.
"""

from __future__ import annotations

import dataclasses
import difflib
import os
import re
from collections.abc import Iterable
from typing import Any


def check_choice(name: str, value: Any, allowed: list | tuple) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {list(allowed)}, got {value!r}")


def check_positive(name: str, value: float, strict: bool = True) -> None:
    if not (value > 0 if strict else value >= 0):
        raise ValueError(f"{name} must be {'>' if strict else '>='} 0, got {value!r}")


def check_range(
    name: str, value: float, low: float, high: float, low_open: bool = False, high_open: bool = False
) -> None:
    above = value > low if low_open else value >= low
    below = value < high if high_open else value <= high
    if not (above and below):
        interval = f"{'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
        raise ValueError(f"{name} must be in {interval}, got {value!r}")


def check_sizes(name: str, sizes: list[int]) -> None:
    if not sizes or any(h < 1 for h in sizes):
        raise ValueError(f"{name} must be a non-empty list of positive layer sizes, got {list(sizes)!r}")


def unknown_key(full_key: str, allowed: Iterable[str]) -> ValueError:
    """The one error of a key a closed schema lacks, with the close matches (or the keys it has)."""
    at, _, key = full_key.rpartition(".")
    allowed = sorted(k for k in allowed if k != "hydra")
    near = difflib.get_close_matches(key, allowed, n=3)
    where = f"{at} has" if at else "the config has"
    hint = f"close matches: {', '.join(near)}" if near else f"{where} {', '.join(allowed)}"
    return ValueError(f"unknown key {full_key} ({hint})")


def schema_key_error(err: BaseException, at: str = "") -> ValueError | None:
    """omegaconf's error for a key that a typed (dataclass) schema lacks, or that a closed (struct) mapping
    such as ``trainer`` lacks, as :func:`unknown_key`'s one line (``at`` prefixed to its full key); None for
    any other error. omegaconf names the schema, the mapping and the key on the error itself
    (``object_type``, ``parent_node``, ``full_key``, ``key``)."""
    schema = getattr(err, "object_type", None)
    full_key, key = getattr(err, "full_key", None), getattr(err, "key", None)
    if not full_key:
        return None
    if dataclasses.is_dataclass(schema):
        names = [f.name for f in dataclasses.fields(schema)]
    else:
        parent = getattr(err, "parent_node", None)
        if not (hasattr(parent, "keys") and "not in struct" in str(err)):
            return None
        names = [str(k) for k in parent.keys()]
    return None if key in names else unknown_key(f"{at}{full_key}", names)


def check_closed(obj: Any, at: str = "") -> None:
    """The typed schemas are closed: a key added with Hydra's ``+key=value`` (which composition lets into
    a structured config) fails here, as the same key without ``+`` fails in Hydra. ``obj`` is what
    ``OmegaConf.to_object`` made of a config: such keys are attributes beside the dataclass's fields."""
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        return
    names = [f.name for f in dataclasses.fields(obj)]
    for key in vars(obj):
        if key not in names:
            raise unknown_key(f"{at}.{key}" if at else key, names)
    for name in names:
        check_closed(getattr(obj, name), f"{at}.{name}" if at else name)


DEVICE_PATTERN = re.compile(r"cpu|cuda(:(\d+))?")
# What a CUDA machine installs instead of the CPU wheel (the Makefile's one place for it).
CUDA_INSTALL = "rm -rf .venv && make venv TORCH_INDEX=https://download.pytorch.org/whl/cu130"


def torch_build() -> tuple[str, str | None]:
    """This torch's version and the CUDA version it was built with (None: a CPU build), read from
    ``torch/version.py`` without importing torch, which takes seconds."""
    import ast
    import importlib.util
    from pathlib import Path

    spec = importlib.util.find_spec("torch")
    try:
        tree = ast.parse(Path(str(spec.origin)).with_name("version.py").read_text())  # type: ignore[union-attr]
        found = {
            t.id: ast.literal_eval(node.value)
            for node in tree.body
            if isinstance(node, (ast.Assign, ast.AnnAssign)) and node.value is not None
            for t in (node.targets if isinstance(node, ast.Assign) else [node.target])
            if isinstance(t, ast.Name) and t.id in ("__version__", "cuda")
        }
        return str(found["__version__"]), found.get("cuda")
    except (AttributeError, KeyError, OSError, SyntaxError, ValueError):  # not the usual layout: ask torch
        import torch

        return torch.__version__, torch.version.cuda


def check_device(device: str, field_name: str = "device") -> None:
    """``cpu``, ``cuda`` or ``cuda:N``; a CUDA device must exist in this torch, on this machine. Checked
    before anything is created; torch is imported only to count the GPUs of a CUDA build."""
    match = DEVICE_PATTERN.fullmatch(str(device))
    if match is None:
        raise ValueError(f"{field_name} must be 'cpu', 'cuda' or 'cuda:N', got {device!r}")
    if device == "cpu":
        return
    version, cuda = torch_build()
    if cuda is None:
        raise ValueError(
            f"{field_name}={device}: this torch ({version}) is built without CUDA; on a CUDA machine "
            f"install a CUDA build ({CUDA_INSTALL}), or use {field_name}=cpu"
        )
    import torch

    count = torch.cuda.device_count()
    index = int(match.group(2) or 0)
    if count == 0:
        visible = os.environ.get("CUDA_VISIBLE_DEVICES")
        seen = f" (CUDA_VISIBLE_DEVICES={visible!r})" if visible is not None else ""
        raise ValueError(
            f"{field_name}={device}: torch {version} (CUDA {cuda}) sees no GPU here{seen}; use "
            f"{field_name}=cpu"
        )
    if index >= count:
        raise ValueError(f"{field_name}={device}: {count} GPU(s) visible here, so cuda:0 to cuda:{count - 1}")
