"""magaisil.checks: each value check's one-line message (the field, what it allows, what it got), the
closed-schema check of a ``+key`` with its close matches, and the torch build read without importing
torch (the device check on this machine's torch: tests/test_config.py)."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from magaisil.checks import (
    check_choice,
    check_closed,
    check_positive,
    check_range,
    check_sizes,
    unknown_key,
)


def test_each_check_names_the_field_what_it_allows_and_what_it_got() -> None:
    check_choice("algo", "bc", ("bc", "ippo"))
    with pytest.raises(ValueError, match=r"^algo must be one of \['bc', 'ippo'\], got 'gail'$"):
        check_choice("algo", "gail", ("bc", "ippo"))
    check_positive("lr", 1e-4)
    check_positive("plot_every", 0, strict=False)
    with pytest.raises(ValueError, match=r"^lr must be > 0, got 0$"):
        check_positive("lr", 0)
    with pytest.raises(ValueError, match=r"^plot_every must be >= 0, got -1$"):
        check_positive("plot_every", -1, strict=False)
    check_range("gamma", 1.0, 0.0, 1.0)
    check_range("clip", 0.2, 0.0, 1.0, low_open=True, high_open=True)
    with pytest.raises(ValueError, match=r"^clip must be in \(0.0, 1.0\), got 1.0$"):
        check_range("clip", 1.0, 0.0, 1.0, low_open=True, high_open=True)
    with pytest.raises(ValueError, match=r"^clip must be in \(0.0, 1.0\], got 0.0$"):
        check_range("clip", 0.0, 0.0, 1.0, low_open=True)
    check_sizes("hidden", [64, 64])
    for bad in ([], [64, 0]):
        with pytest.raises(ValueError, match=r"^hidden must be a non-empty list of positive layer sizes"):
            check_sizes("hidden", bad)


def test_an_unknown_key_offers_its_close_matches_or_the_keys_there_are() -> None:
    keys = ["episodes", "epochs", "seed", "hydra"]
    assert str(unknown_key("episode", keys)) == "unknown key episode (close matches: episodes)"
    # no close match: the keys of that level, Hydra's own left out
    assert str(unknown_key("algo.zzz", keys)) == "unknown key algo.zzz (algo has episodes, epochs, seed)"
    assert str(unknown_key("zzz", keys)) == "unknown key zzz (the config has episodes, epochs, seed)"


@dataclass
class Inner:
    lr: float = 0.1


@dataclass
class Outer:
    name: str = "x"
    inner: Inner = field(default_factory=Inner)


def test_a_key_beside_a_schemas_fields_fails_at_its_path() -> None:
    """What OmegaConf.to_object makes of ``+inner.lrr=1``: an attribute beside the dataclass's fields."""
    check_closed(Outer())
    check_closed(Outer)  # a class, not a config: nothing to check
    extra = Outer()
    extra.inner.lrr = 1  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match=r"^unknown key inner.lrr \(close matches: lr\)$"):
        check_closed(extra)
    top = Outer()
    top.nmae = "y"  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match=r"^unknown key nmae \(close matches: name\)$"):
        check_closed(top)


def test_the_torch_build_is_read_without_importing_torch() -> None:
    """torch_build reads torch/version.py; it agrees with torch's own, and leaves torch unimported."""
    code = (
        "import sys; from magaisil.checks import torch_build; v, c = torch_build(); "
        "print('torch' in sys.modules); import torch; print(v == torch.__version__, c == torch.version.cuda)"
    )
    repo = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], cwd=repo, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True", "True"]
