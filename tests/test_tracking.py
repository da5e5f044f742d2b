"""MLflow tracking: artifacts next to the store whatever the working directory, flattened params."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from mlflow.tracking import MlflowClient

from magaisil.training.tracking import Tracker, artifact_root_of, flatten


def test_artifact_root_is_derived_from_the_store() -> None:
    assert artifact_root_of("sqlite:////data/x/mlflow.db") == Path("/data/x/mlartifacts")
    assert artifact_root_of("sqlite:///rel/mlflow.db") == Path.cwd() / "rel" / "mlartifacts"
    assert artifact_root_of("http://127.0.0.1:5000") is None  # a server keeps its own artifact root


def test_a_run_started_elsewhere_writes_its_artifacts_next_to_the_store(
    tmp_path: Path, empty_db: Path
) -> None:
    store, elsewhere = tmp_path / "store", tmp_path / "elsewhere"
    store.mkdir()
    elsewhere.mkdir()
    shutil.copy(empty_db, store / "mlflow.db")
    (elsewhere / "note.txt").write_text("kept")
    old = Path.cwd()
    os.chdir(elsewhere)
    try:
        t = Tracker(f"sqlite:///{store}/mlflow.db", "exp", "run")
        t.log_artifact("note.txt", "notes")
        t.end()
    finally:
        os.chdir(old)
    client = MlflowClient(f"sqlite:///{store}/mlflow.db")
    exp = client.get_experiment_by_name("exp")
    assert exp.artifact_location == (store / "mlartifacts" / "exp").as_uri()
    saved = store / "mlartifacts" / "exp" / t.run_id / "artifacts" / "notes" / "note.txt"
    assert saved.read_text() == "kept"
    assert not (elsewhere / "outputs").exists() and not (elsewhere / "mlartifacts").exists()


def test_flatten_nests_keys_with_dots_and_truncates_long_values() -> None:
    flat = flatten({"algo": {"ppo": {"gamma": 0.99}}, "seed": 3, "long": "x" * 7000})
    assert flat == {"algo.ppo.gamma": "0.99", "seed": "3", "long": "x" * 6000}
