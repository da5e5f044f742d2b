"""Checks before creation, in every app: a bad value fails in one line naming its field, from the app's Hydra
callback (before Hydra creates a directory or writes a file, before any MLflow run), quickly.

The walk runs each app's callback in-process on the composed config; a few cases run the command line in a
subprocess, which must leave the working directory empty and spend little CPU (the issue asks < 3 s for a
value the schema checks; one the env, task or trainer checks needs torch and the judges imported first)."""

from __future__ import annotations

import resource
import subprocess
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from test_train_app import cli

from magaisil import cli as app_cli
from magaisil.callbacks import CheckBeforeRun, RefuseExistingRuns
from magaisil.train import CONF_DIR

# app -> (its config, its callback, the arguments every case adds, [(bad override, field named)])
BAD = {
    "train": (
        "train",
        RefuseExistingRuns,
        [],
        [
            ("env.num_followers=0", "env.num_followers must be >= 1"),
            ("env.num_followers=-1", "env.num_followers must be >= 1"),
            ("seed=-1", "seed must be >= 0"),
            ("seeds=[0,-2]", "seeds must be"),
            ("episodes=-5", "episodes must be > 0"),
            ("trainer.epsilon=2", "epsilon must lie in [0, 1]"),
            ("trainer.epsilom=0.1", "unknown key trainer.epsilom (close matches: epsilon)"),
            ("+trainer.epsilom=0.1", "unknown key trainer.epsilom (close matches: epsilon)"),
            ("trainer.budget=0", "trainer.budget"),
            ("algo.ppo.lr=0", "algo.ppo.lr must be > 0"),
            ("task.width=-3", "width"),
            ("demos.path=/nonexistent/demos.pt", "/nonexistent/demos.pt"),
            # the review page's values, checked without binding its port
            ("trainer=browser trainer.port=70000", "port must be an int in [0, 65535]"),
            ("trainer=browser trainer.host=10.1.2.3", "is not a loopback address"),
            ("trainer=browser trainer.show_at_once=12", "show_at_once must be an int in [1, 9]"),
        ],
    ),
    "demos": (
        "demos_app",
        CheckBeforeRun,
        [],
        [
            ("seed=-1", "seed must be >= 0"),
            ("episodes=0", "episodes must be > 0"),
            ("env.num_followers=0", "env.num_followers must be >= 1"),
        ],
    ),
    "evaluate": (
        "evaluate",
        CheckBeforeRun,
        ["checkpoint=/nonexistent"],
        [
            ("seed=-1", "seed must be >= 0"),
            ("episodes=0", "episodes must be > 0"),
            ("task.width=-3", "width"),
        ],
    ),
}
CASES = [(app, bad, named) for app, (_, _, _, cases) in BAD.items() for bad, named in cases]


def refusal(app: str, bad: str, root: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """The app's one-line refusal of ``bad``: from composition (an unknown key) or from its callback."""
    config_name, callback, extra, _ = BAD[app]
    monkeypatch.setattr(app_cli, "_ONE_LINE", True)
    where = [f"run_dir={root / 'run'}", f"mlflow.tracking_uri=sqlite:///{root}/mlflow.db"]
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        try:
            cfg = compose(config_name, [*(where if app == "train" else []), *extra, *bad.split()], True)
        except Exception as err:  # what run_app turns into the one line
            return str(app_cli.AppError(err).code)
        with pytest.raises(SystemExit) as stop:
            callback().on_run_start(cfg, config_name=config_name)
    return str(stop.value.code)


@pytest.mark.parametrize(("app", "bad", "named"), CASES)
def test_a_bad_value_is_one_line_naming_its_field_before_anything_exists(
    app: str, bad: str, named: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    line = refusal(app, bad, tmp_path, monkeypatch)
    assert "\n" not in line and line.startswith("magaisil: error: ") and named in line, line
    assert "+trainer" not in line.replace(bad, "")  # never Hydra's "use +key" hint
    assert list(tmp_path.iterdir()) == []  # no run dir, no MLflow store


def cpu_of(app: str, *args: str, cwd: Path) -> tuple[subprocess.CompletedProcess, float]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = cli(app, *args, cwd=cwd)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return proc, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


@pytest.mark.parametrize(
    ("app", "args", "named", "cpu_s"),
    [
        ("train", ["seed=-1"], "seed must be >= 0", 3.0),
        ("train", ["trainer.epsilom=0.1"], "unknown key trainer.epsilom", 3.0),
        ("demos", ["seed=-1"], "seed must be >= 0", 3.0),
        ("evaluate", ["checkpoint=/nonexistent", "episodes=0"], "episodes must be > 0", 3.0),
        # these load their checkers first: torch for the env, torch and tensordict for the judges
        ("train", ["env.num_followers=0"], "env.num_followers must be >= 1", 8.0),
        ("train", ["trainer.epsilon=2"], "epsilon must lie in [0, 1]", 15.0),
    ],
)
def test_the_command_line_refuses_quickly_and_creates_nothing(
    app: str, args: list[str], named: str, cpu_s: float, tmp_path: Path
) -> None:
    store = ["mlflow.tracking_uri=sqlite:///mlflow.db"] if app == "train" else []
    proc, cpu = cpu_of(app, *args, *store, cwd=tmp_path)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1 and len(lines) == 1 and named in lines[0], proc.stderr[-2000:]
    assert list(tmp_path.iterdir()) == []  # no outputs/, no run dir, no MLflow store
    assert cpu < cpu_s, f"{cpu:.1f} s of CPU"
