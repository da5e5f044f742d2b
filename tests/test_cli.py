"""magaisil.cli: an error as one line (Hydra's noise left out, the cause kept), the advice for a task given
as a file path, the device hint before Hydra runs, and the app's one-line failure. The apps' commands end
to end: tests/test_train_app.py, tests/test_demos_app.py; the closed-schema error: tests/test_config.py."""

from __future__ import annotations

from pathlib import Path

import pytest

from magaisil import checks
from magaisil.cli import AppError, device_hint, one_line, task_file_advice, task_path_hint


def test_one_line_drops_hydras_noise_and_keeps_the_cause() -> None:
    err = ValueError(
        "Key 'lrr' not in 'PPOConfig'\n    full_key: algo.ppo.lrr\n    object_type=PPOConfig\n"
        "Available options:\n\tmagaisil\n\tbc_schema\nConfig search path:\n\tprovider=hydra"
    )
    assert one_line(err) == "Key 'lrr' not in 'PPOConfig' Available options: magaisil"
    try:
        try:
            raise KeyError("episodes")
        except KeyError as cause:
            raise RuntimeError("Error parsing override 'episodes=x'") from cause
    except RuntimeError as wrapped:
        assert one_line(wrapped) == "Error parsing override 'episodes=x': 'episodes'"
    assert one_line(ValueError("")) == "ValueError"  # nothing to say: the exception's type


def test_a_task_file_path_gets_the_command_that_finds_it(tmp_path: Path) -> None:
    assert task_file_advice(tmp_path / "none.yaml") == f"there is no file {tmp_path / 'none.yaml'}"
    (tmp_path / "task").mkdir()
    placed = tmp_path / "task" / "mine.yaml"
    placed.write_text("name: mine\n")
    assert task_file_advice(placed) == f"here: --config-dir {tmp_path} task=mine"
    loose = tmp_path / "mine.yml"
    loose.write_text("name: mine\n")
    assert task_file_advice(loose) == (
        f"here: put it in {tmp_path / 'task'}/ as mine.yaml and pass --config-dir {tmp_path} task=mine"
    )
    hint = task_path_hint(["episodes=3", f"task={placed}"])
    assert hint == (
        f"task={placed}: a task file is given as --config-dir DIR task=NAME, for DIR/task/NAME.yaml "
        f"(here: --config-dir {tmp_path} task=mine)"
    )
    assert task_path_hint(["task=task2", "episodes=3"]) is None  # a config name, not a path


def test_a_cuda_device_this_torch_cannot_give_is_named_before_hydra_runs(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(checks, "torch_build", lambda: ("2.13.0+cpu", None))
    hint = device_hint(["episodes=3", "device=cpu,cuda:1"])  # a sweep's values, each checked
    assert hint is not None and hint.startswith(
        "device=cuda:1: this torch (2.13.0+cpu) is built without CUDA"
    )
    assert device_hint(["device=cpu"]) is None and device_hint(["algo.device_note=cuda"]) is None


def test_an_app_error_is_one_line_with_the_way_to_the_traceback() -> None:
    err = AppError(ValueError("episodes must be > 0, got 0"))
    assert (
        err.code
        == "magaisil: error: episodes must be > 0, got 0  (HYDRA_FULL_ERROR=1 for the full traceback)"
    )
    assert isinstance(err, SystemExit) and isinstance(err.error, ValueError)
