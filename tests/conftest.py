"""Fixtures shared by the test modules that train and log to MLflow."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient


@pytest.fixture(scope="session")
def empty_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An empty MLflow sqlite store with its schema, made once per test session in its temporary root
    (creating the schema takes ~10 s); tests copy it. Written under another name and renamed, so a
    half-made file is never seen as the template."""
    path = tmp_path_factory.getbasetemp() / "mlflow-template.db"
    if not path.exists():
        tmp = path.with_name(f"mlflow-template-{os.getpid()}.db")
        MlflowClient(f"sqlite:///{tmp}").search_experiments()
        os.replace(tmp, path)
    return path


@pytest.fixture(scope="session")
def paper_sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny paper sweep of tests/report_fixtures.py, trained once per test session (a few minutes on two
    cores) and read by the report's tests, which must not change it (a test that does works on a copy)."""
    from filelock import FileLock
    from report_fixtures import train_tiny_sweep

    # Under pytest-xdist each worker has its own basetemp; their parent is shared, so the workers whose
    # files read the sweep train it once between them (the first to ask trains, the others wait).
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent
    sweep, done = root / "paper-sweep", root / "paper-sweep.done"
    with FileLock(str(root / "paper-sweep.lock")):
        if not done.exists():
            shutil.rmtree(sweep, ignore_errors=True)  # a half-made one from a crashed worker
            sweep.mkdir()
            train_tiny_sweep(sweep)
            done.touch()
    return sweep


@pytest.fixture
def percentile_intervals(monkeypatch: pytest.MonkeyPatch) -> None:
    """Pin rliable's percentile-bootstrap interval of the mean (conf/report/statistics.yaml's option; the
    report's default is Student's t, tested in tests/test_report_coverage.py)."""
    from magaisil.report import robust

    monkeypatch.setattr(robust, "MEAN_INTERVAL", "percentile")
