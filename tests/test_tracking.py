"""MLflow tracking: artifacts next to the store whatever the working directory, flattened params, run names
that tell runs apart, run-state series written where they change."""

from __future__ import annotations

import math
import os
import shutil
import sqlite3
from pathlib import Path

from mlflow.tracking import MlflowClient

from magaisil.training.tracking import StateSeries, Tracker, artifact_root_of, default_run_name, flatten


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


def test_run_names_are_the_run_dir_below_outputs_so_different_runs_differ(tmp_path: Path) -> None:
    names = [
        default_run_name("/home/u/magaisil/outputs/runs/main"),  # make train
        default_run_name("/home/u/magaisil/outputs/runs/batch/seed0"),  # seeds=[0,1,2] run_dir=.../batch
        default_run_name(
            "/home/u/magaisil/outputs/sweeps/2026-01-02_03-04-05/task1/magaisil-suboptimal/seed0"
        ),
        default_run_name("/home/u/magaisil/outputs/runs/task1/magaisil-suboptimal/seed0"),
    ]
    assert names == [
        "runs/main",
        "runs/batch/seed0",
        "sweeps/2026-01-02_03-04-05/task1/magaisil-suboptimal/seed0",
        "runs/task1/magaisil-suboptimal/seed0",
    ]
    assert (
        default_run_name("/scratch/me/sweep/task1/magail-optimal/seed3") == "sweep/task1/magail-optimal/seed3"
    )
    assert default_run_name("/a/outputs/b/outputs/runs/x") == "runs/x"  # the innermost outputs/ folder
    old = Path.cwd()
    os.chdir(tmp_path)
    try:
        (tmp_path / "outputs").mkdir()
        assert default_run_name("outputs/runs/main") == "runs/main"  # relative to the working directory
    finally:
        os.chdir(old)


def step_function(points: list[tuple[int, float]], step: int) -> float:
    """The value a step-function series holds at ``step``: its last point at or before it."""
    return [v for s, v in points if s <= step][-1]


def test_state_series_writes_changes_only_and_keeps_every_value_as_a_step_function() -> None:
    batches = [  # (episode count, judge.asked, ppo loss): several batches share a step; asked often holds
        (0, 0.0, 0.5),
        (0, 0.0, 0.4),
        (2, 2.0, 0.3),
        (3, 2.0, 0.2),
        (5, 2.0, 0.1),
        (8, 6.0, 0.0),
        (9, 6.0, -0.1),
        (12, 6.0, -0.2),
    ]
    series = StateSeries()
    rows = [
        r
        for step, asked, loss in batches
        for r in series.thin(step, {"judge/asked": asked, "ppo/loss": loss})
    ]
    rows += series.close()
    asked = [(s, m["judge/asked"]) for s, m in rows if "judge/asked" in m]
    # changes at 0, 2 and 8, each preceded by the replaced value's last step (5), and the end (12)
    assert asked == [(0, 0.0), (2, 2.0), (5, 2.0), (8, 6.0), (12, 6.0)]
    assert all(step_function(asked, step) == value for step, value, _ in batches)
    losses = [(s, m["ppo/loss"]) for s, m in rows if "ppo/loss" in m]
    assert losses == [(step, loss) for step, _, loss in batches]  # an update's metric: every batch
    assert series.close() == []  # closed once: nothing left to write


def test_state_series_resumes_from_its_held_values_and_treats_nan_as_a_value() -> None:
    nan = float("nan")
    a = StateSeries()
    [(step, first)] = a.thin(0, {"end/success": 0.0, "pool/fill_leader": nan})
    assert step == 0 and first["end/success"] == 0.0 and math.isnan(first["pool/fill_leader"])
    b = StateSeries()
    b.held = {k: list(v) for k, v in a.held.items()}  # what a checkpoint carries
    for s in (a, b):
        assert s.thin(4, {"end/success": 0.0, "pool/fill_leader": nan}) == [(4, {})]  # NaN holds as NaN
        assert s.thin(7, {"end/success": 1.0, "pool/fill_leader": nan}) == [
            (4, {"end/success": 0.0}),
            (7, {"end/success": 1.0}),
        ]
        [(end, last)] = s.close()
        assert end == 7 and list(last) == ["pool/fill_leader"] and math.isnan(last["pool/fill_leader"])


def test_software_environment_names_the_stack_and_the_cpu_capability() -> None:
    import torch

    from magaisil.training.tracking import software_environment

    env = software_environment()
    assert env["env.torch"] == torch.__version__  # the installed distribution's version, local label kept
    assert env["env.cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert {"env.torchrl", "env.tensordict", "env.numpy", "env.python", "env.machine"} <= set(env)


def _store(tmp_path: Path, empty_db: Path) -> str:
    shutil.copy(empty_db, tmp_path / "mlflow.db")
    return f"sqlite:///{tmp_path}/mlflow.db"


def _rows(n_batches: int) -> list[list[tuple[int, dict[str, float]]]]:
    """Per call, rows as the loop writes them: episode rows and a batch row, steps not monotonic."""
    calls = []
    for b in range(n_batches):
        rows = [
            (3 * b + e, {"episode/length": 10.0 * b + e, "eval_return/leader_0": -0.5 * e}) for e in range(3)
        ]
        rows.append((256 * (b + 1), {f"ppo/m{j}": b + j / 7 for j in range(1200)}))  # 1207 a call: 2 chunks
        rows.append((0, {"budget/episodes": 1000.0 + b}))  # a step written again later
        calls.append(rows)
    return calls


def _history(uri: str, run_id: str, name: str) -> list[tuple[int, float]]:
    points = MlflowClient(uri).get_metric_history(run_id, name)
    return sorted((m.step, m.value) for m in points)


def test_queued_metrics_are_all_written_by_the_end_with_the_synchronous_values_and_steps(
    tmp_path: Path, empty_db: Path
) -> None:
    uri = _store(tmp_path, empty_db)
    runs = {}
    for asynchronous in (False, True):
        t = Tracker(uri, "exp", f"async={asynchronous}", asynchronous=asynchronous)
        for rows in _rows(4):
            t.log_metrics(rows)
        t.end()
        runs[asynchronous] = t.run_id
    query = "SELECT key, step, value, timestamp FROM metrics WHERE run_uuid = ? ORDER BY key, step, value"
    with sqlite3.connect(tmp_path / "mlflow.db") as db:  # every queued value is a row of the store
        sync, queued = (db.execute(query, (runs[a],)).fetchall() for a in (False, True))
    assert len(queued) == 4 * 1207 and len({r[0] for r in queued}) == 1203
    assert [r[:3] for r in queued] == [r[:3] for r in sync]  # the synchronous run's keys, steps, values
    assert len({r[3] for r in queued if r[0] == "ppo.m7"}) <= 4  # each call's time, not the write's
    assert _history(uri, runs[True], "ppo.m7") == [(256 * (b + 1), b + 1.0) for b in range(4)]
    assert _history(uri, runs[True], "budget.episodes") == [(0, 1000.0 + b) for b in range(4)]
    assert MlflowClient(uri).get_run(runs[True]).info.status == "FINISHED"


def test_reads_wait_for_the_queued_metrics_so_a_resume_sees_every_point(
    tmp_path: Path, empty_db: Path
) -> None:
    uri = _store(tmp_path, empty_db)
    t = Tracker(uri, "exp", "run")
    t.log_metrics([(e, {"episode/length": float(e)}) for e in range(50)])
    assert t.last_step("episode/length") == 49  # the tracker's own read waits for its queue
    t.log_metrics([(50 + e, {"episode/length": 1.0}) for e in range(7)])
    assert t.points("episode/length") == 57
    t.log_metrics([(57, {"episode/length": 2.0})])
    t.end("KILLED")  # a crash path ends the run: its queue is written first
    resumed = Tracker(uri, "exp", "run", run_id=t.run_id)
    assert resumed.last_step("episode/length") == 57 and resumed.history("episode/length")[-1] == (57, 2.0)


def test_a_failed_queued_write_is_raised_in_one_line_from_then_on_and_ends_the_run_failed(
    tmp_path: Path, empty_db: Path
) -> None:
    import pytest

    from magaisil.training.tracking import MetricsNotWritten

    uri = _store(tmp_path, empty_db)
    t = Tracker(uri, "exp", "run")
    t.log_metrics([(0, {"a": 1.0})])
    t.flush()
    real = t.client.log_batch

    def broken(*args, **kwargs):
        raise OSError("disk full")

    t.client.log_batch = broken  # type: ignore[method-assign]
    t.log_metrics([(1, {"a": 2.0})])  # queued: the failure comes later, in the writer thread
    with pytest.raises(MetricsNotWritten) as caught:
        t.flush()
    message = str(caught.value)
    assert "\n" not in message and t.run_id in message and "step 1" in message and "disk full" in message
    t.client.log_batch = real  # type: ignore[method-assign]
    with pytest.raises(MetricsNotWritten):  # sticky: the next call says it again, and writes nothing
        t.log_metrics([(2, {"a": 3.0})])
    t.end("FINISHED")  # already seen by a caller: ends FAILED without raising over the cause
    assert _history(uri, t.run_id, "a") == [(0, 1.0)]
    assert MlflowClient(uri).get_run(t.run_id).info.status == "FAILED"
    Tracker(uri, "exp", "run", run_id=t.run_id)  # its resume writes the batch the journal kept
    assert _history(uri, t.run_id, "a") == [(0, 1.0), (1, 2.0)]


def test_an_unseen_failed_write_is_raised_by_the_end(tmp_path: Path, empty_db: Path) -> None:
    import pytest

    from magaisil.training.tracking import MetricsNotWritten

    uri = _store(tmp_path, empty_db)
    t = Tracker(uri, "exp", "run")
    t.client.log_batch = lambda *a, **k: (_ for _ in ()).throw(OSError("gone"))  # type: ignore[method-assign]
    t.log_metrics([(5, {"a": 1.0})])
    with pytest.raises(MetricsNotWritten, match="step 5 on not written: OSError"):
        t.end()
    assert MlflowClient(uri).get_run(t.run_id).info.status == "FAILED"


def test_the_interpreter_exit_writes_what_is_still_queued(tmp_path: Path, empty_db: Path) -> None:
    import subprocess
    import sys

    uri = _store(tmp_path, empty_db)
    t = Tracker(uri, "exp", "run")  # the run exists before the child writes to it
    script = (
        "from magaisil.training.tracking import Tracker\n"
        f"t = Tracker({uri!r}, 'exp', '', run_id={t.run_id!r}, reopen=False)\n"
        "t.log_metrics([(s, {'x': s / 2}) for s in range(3000)])\n"  # no flush, no end: exit
    )
    subprocess.run([sys.executable, "-c", script], check=True, cwd=Path(__file__).resolve().parents[1])
    assert _history(uri, t.run_id, "x") == [(s, s / 2) for s in range(3000)]


def test_a_killed_job_loses_no_queued_metric_its_resume_writes_them_before_it_reads(
    tmp_path: Path, empty_db: Path
) -> None:
    import subprocess
    import sys

    uri = _store(tmp_path, empty_db)
    t = Tracker(uri, "exp", "run")
    t.log_metrics([(0, {"x": -1.0})])
    t.end("FINISHED")
    script = (  # the writer never gets to the batches, then the process dies without its exit handlers
        "import os\n"
        "from magaisil.training import metricqueue\n"
        "from magaisil.training.tracking import Tracker\n"
        f"t = Tracker({uri!r}, 'exp', '', run_id={t.run_id!r})\n"
        "metricqueue._WRITER.submit = lambda job: None\n"
        "t.log_metrics([(s, {'x': s / 2, 'y': 1.0}) for s in range(1, 1500)])\n"
        "os._exit(9)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], cwd=Path(__file__).resolve().parents[1])
    assert done.returncode == 9
    assert _history(uri, t.run_id, "x") == [(0, -1.0)]  # nothing reached the store
    journal = tmp_path / "mlflow.db.queued" / t.run_id
    assert len(list(journal.glob("*.json"))) == 3  # 2998 metrics: three batches of up to 1000
    resumed = Tracker(uri, "exp", "run", run_id=t.run_id)
    assert resumed.last_step("x") == 1499 and not list(journal.iterdir())
    assert _history(uri, t.run_id, "x") == [(s, s / 2 if s else -1.0) for s in range(1500)]
    assert len(_history(uri, t.run_id, "y")) == 1499
