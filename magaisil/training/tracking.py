"""MLflow logging for one training job: one run, metrics in batches, artifacts, safe under parallel sweeps.

What a run's metrics are logged against (MLflow's ``step``): one axis, the seed's frames (env steps). A
finished episode's metrics (``eval_return.*``, ``episode.length``, ``episode.success``, the end-reason counts
``end.<reason>``) at the frame it ended; everything a collector batch logs (``ppo.*``, ``disc.*``, ``time.*``,
``judge.*``, ``pool.*``, ``demos.*``) at the frames so far, the batch included; both with the episodes
finished by then as ``progress.episodes`` at the same step (a report maps frames to episodes through it;
runs started before log their episodes' metrics at the episode number, and keep doing so when resumed).
``budget.episodes`` (the episode budget, at frame 0 and at each extension) and ``warmstart.loss_<group>``
(the behaviour-cloning warm start's last losses, at frame 0) are on the frames axis too.

Parallel jobs of a sweep share one local sqlite store, whose writers would race on schema creation and
lock each other; every write here takes an exclusive file lock beside the database and retries on a
transient "database is locked", so a sweep neither loses nor corrupts a run. Artifacts go next to the store
(``sqlite:///X/mlflow.db`` -> ``X/mlartifacts``), wherever the job was started from.

Metrics are written off the training thread (:mod:`magaisil.training.metricqueue`): a sqlite
store's runs queue them for the process's one writer thread, under the same lock and retries, journaled
until written. Everything else a tracker does waits for its queued metrics first (:meth:`Tracker.flush`):
its reads see every point, its artifacts, tags and end come after its metrics, as when they were
synchronous; the run's end (the loop ends the run in its ``finally``, a Ctrl-C's and a crash's too) and the
interpreter's exit flush the queue, and a killed job's reopen (its resume) writes what the journal holds.
"""

from __future__ import annotations

import fcntl
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from mlflow.entities import Metric, Param
from mlflow.tracking import MlflowClient

from magaisil.training.metricqueue import MetricQueue, MetricsNotWritten


def _sqlite_path(uri: str) -> Path | None:
    return Path(uri.removeprefix("sqlite:///")) if uri.startswith("sqlite:///") else None


def artifact_root_of(tracking_uri: str) -> Path | None:
    """``X/mlartifacts`` for a sqlite store at ``X/mlflow.db``; None (the server's default) otherwise."""
    db = _sqlite_path(tracking_uri)
    return db.resolve().parent / "mlartifacts" if db is not None else None


def flatten(cfg: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    """Nested config -> {"algo.ppo.gamma": "0.99", ...} (MLflow params are strings of <= 6000 chars)."""
    out: dict[str, str] = {}
    for k, v in cfg.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out |= flatten(v, key + ".")
        else:
            out[key] = str(v)[:6000]
    return out


# Metrics that describe the run's state (counts and levels, not one batch's update): end reasons (per
# episode), the offer desk's counts, the pool's fill and swaps, the demonstrations' mean return (per batch).
# Most of them do not change from one row to the next, so :class:`StateSeries` writes each as a step function.
STATE_PREFIXES = ("end/", "judge/", "pool/fill_", "pool/swaps", "demos/")
EPISODES_AT = "progress/episodes"  # per batch and episode row: the episodes finished by its frames step
BUDGET = "budget/episodes"  # the budget from frame 0 on; an extension (resume=... episodes=N) adds a point


ENVIRONMENT_TAG = "env."  # MLflow tags of what computed a run's numbers (software_environment)


def software_environment() -> dict[str, str]:
    """What a run's numbers depend on beyond the code: the versions of the numerical stack and the CPU
    capability ATen dispatched to (``ATEN_CPU_CAPABILITY`` changes it), logged as ``env.*`` tags so that a
    report says what made its numbers (a run of 1000 episodes diverges between capabilities)."""
    import platform
    from importlib import metadata

    import torch

    out = {"python": platform.python_version(), "cpu_capability": torch.backends.cpu.get_cpu_capability()}
    for package in ("torch", "torchrl", "tensordict", "numpy"):
        try:
            out[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[package] = "absent"
    out["machine"] = f"{platform.machine()}, {platform.processor() or 'cpu'}"
    return {f"{ENVIRONMENT_TAG}{k}": v for k, v in out.items()}


def default_run_name(run_dir: str | Path) -> str:
    """The MLflow run name of a run without ``mlflow.run_name``: its run directory below the ``outputs``
    folder that holds it (``runs/main``, ``runs/task1/magaisil-suboptimal/seed0``,
    ``sweeps/paper/task1/magaisil_suboptimal/seed3``), else its last four parts: the main run, a batch's
    seed and a sweep's job differ by name as by directory. A resume keeps the run, so its name stays."""
    parts = Path(run_dir).resolve().parts
    below = [i for i, p in enumerate(parts[:-1]) if p == "outputs"]
    return "/".join(parts[below[-1] + 1 :] if below else parts[-4:])


def _same(a: float, b: float) -> bool:
    return a == b or (a != a and b != b)  # NaN holds as NaN


class StateSeries:
    """The run-state metrics of a batch's row, written only where they change.

    A value goes to MLflow at the step where it changes, preceded by the value it replaces at the last step
    that held it (so a chart draws a step, not a ramp), and each held value once more when the run closes
    (:meth:`close`). The series keeps every value the per-batch rows had, read as a step function, with ~20
    of a row's ~48 metrics left out of most batches: MLflow's sqlite store costs ~0.1 ms a metric, and a
    seed batch writes every seed's rows. ``held`` goes into the checkpoint, so a resumed run writes the
    same points as the uninterrupted one.
    """

    def __init__(self) -> None:
        # name -> [value, the last step that held it, the last step it was written at]
        self.held: dict[str, list[float]] = {}

    def thin(self, step: int, metrics: dict[str, float]) -> list[tuple[int, dict[str, float]]]:
        """(step, metrics) rows to write for ``metrics`` at ``step``: its other metrics and its changed
        state metrics at ``step``, earlier rows for the values they replace."""
        now: dict[str, float] = {}
        earlier: dict[int, dict[str, float]] = {}
        for name, value in metrics.items():
            if not name.startswith(STATE_PREFIXES):
                now[name] = value
                continue
            held = self.held.get(name)
            if held is not None and _same(held[0], value):
                held[1] = step
                continue
            if held is not None and held[1] != held[2]:
                earlier.setdefault(int(held[1]), {})[name] = held[0]
            now[name] = value
            self.held[name] = [value, step, step]
        return [*sorted(earlier.items()), (step, now)]

    def close(self) -> list[tuple[int, dict[str, float]]]:
        """The rows that end each series at the last step its value held (the run's end)."""
        rows: dict[int, dict[str, float]] = {}
        for name, held in self.held.items():
            if held[1] != held[2]:
                rows.setdefault(int(held[1]), {})[name] = held[0]
                held[2] = held[1]
        return sorted(rows.items())


class Tracker:
    """One MLflow run: created fresh, or reopened by id when a job resumes."""

    def __init__(
        self,
        tracking_uri: str,
        experiment: str,
        run_name: str,
        run_id: str | None = None,
        artifact_root: str | Path | None = None,
        reopen: bool = True,
        asynchronous: bool = True,
    ) -> None:
        """``artifact_root`` (default: next to a sqlite store) holds a new experiment's artifacts;
        ``reopen=False`` adds to an existing run without marking it RUNNING (an evaluation of it);
        ``asynchronous=False`` (and a store other than sqlite) writes metrics before :meth:`log_metrics`
        returns."""
        artifact_root = artifact_root if artifact_root is not None else artifact_root_of(tracking_uri)
        db = _sqlite_path(tracking_uri)
        if db is not None:
            db = db.resolve()
            db.parent.mkdir(parents=True, exist_ok=True)
            tracking_uri = f"sqlite:///{db}"
        self._lock_path = (db.parent / (db.name + ".lock")) if db else None
        self.tracking_uri = tracking_uri
        with (
            self._locked()
        ):  # the client's constructor creates the schema of a fresh store: one job at a time
            self.client = MlflowClient(tracking_uri=tracking_uri)
            exp = self.client.get_experiment_by_name(experiment)
            if exp is None:
                location = (Path(artifact_root).resolve() / experiment).as_uri() if artifact_root else None
                exp_id = self.client.create_experiment(experiment, artifact_location=location)
            else:
                exp_id = exp.experiment_id
            if run_id is None:
                run_id = self.client.create_run(exp_id, run_name=run_name).info.run_id
            elif reopen:
                self.client.update_run(run_id, status="RUNNING")
        self.run_id, self.experiment_id = run_id, exp_id
        journal = db.parent / (db.name + ".queued") if db else None
        self._metrics = MetricQueue(self._log_batch, run_id, journal, asynchronous)
        if reopen:
            self._metrics.replay()  # what a killed job of this run queued and never wrote

    @contextmanager
    def _locked(self) -> Iterator[None]:
        if self._lock_path is None:
            yield
            return
        with open(self._lock_path, "a") as fh:
            fcntl.flock(fh, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(fh, fcntl.LOCK_UN)

    def _write(self, fn, *args, **kwargs) -> Any:
        for attempt in range(6):
            try:
                with self._locked():
                    return fn(*args, **kwargs)
            except Exception as err:  # sqlite "database is locked" surfaces as several exception types
                if "locked" not in str(err).lower() or attempt == 5:
                    raise
                time.sleep(0.2 * 2**attempt)
        return None

    def _log_batch(self, metrics: list[Metric]) -> None:
        self._write(self.client.log_batch, self.run_id, metrics=metrics)

    def flush(self) -> None:
        """Wait until this run's queued metrics are written; a queued write's failure is raised here and at
        every later call."""
        self._metrics.flush()

    def log_params(self, params: Mapping[str, str]) -> None:
        self.flush()
        existing = self.client.get_run(self.run_id).data.params
        items = [Param(k, v) for k, v in params.items() if k not in existing]
        for i in range(0, len(items), 100):
            self._write(self.client.log_batch, self.run_id, params=items[i : i + 100])

    def log_metrics(self, rows: list[tuple[int, Mapping[str, float]]]) -> None:
        """rows: (step, {name: value}); written in batches of up to 1000 metrics, by the writer thread
        unless the tracker is synchronous. An earlier queued write's failure is raised here."""
        now = int(time.time() * 1000)
        metrics = [Metric(k.replace("/", "."), float(v), now, step) for step, m in rows for k, v in m.items()]
        for i in range(0, len(metrics), 1000):
            self._metrics.put(metrics[i : i + 1000])

    def history(self, metric: str) -> list[tuple[int, float]]:
        """(step, value) of every point of ``metric``, in step order."""
        self.flush()
        points = self.client.get_metric_history(self.run_id, metric.replace("/", "."))
        return [(m.step, m.value) for m in sorted(points, key=lambda m: (m.step, m.timestamp))]

    def last_step(self, metric: str) -> int:
        """Last step logged for ``metric`` (-1 if none): a resumed job skips what was already logged."""
        self.flush()
        history = self.client.get_metric_history(self.run_id, metric.replace("/", "."))
        return max((m.step for m in history), default=-1)

    def points(self, metric: str) -> int:
        """How many points ``metric`` has (a resumed job skips the batches already logged)."""
        self.flush()
        return len(self.client.get_metric_history(self.run_id, metric.replace("/", ".")))

    @staticmethod
    def store_exists(tracking_uri: str) -> bool:
        """False for a sqlite store whose file is not there (opening it would create an empty one)."""
        db = _sqlite_path(tracking_uri)
        return db is None or db.is_file()

    def log_artifact(self, path: str | Path, artifact_path: str | None = None) -> None:
        self.flush()
        if Path(path).exists():
            self._write(self.client.log_artifact, self.run_id, str(path), artifact_path)

    def set_tag(self, key: str, value: str) -> None:
        self.flush()
        self._write(self.client.set_tag, self.run_id, key, value)

    def end(self, status: str = "FINISHED") -> None:
        """End the run once its queued metrics are written. A failed write ends it FAILED, and is raised
        unless a caller has already seen it (a loop's ``finally`` then ends it without hiding the cause)."""
        seen = self._metrics.reported
        try:
            self.flush()
        except MetricsNotWritten:
            self._write(self.client.set_terminated, self.run_id, "FAILED")
            if not seen:
                raise
            return
        self._write(self.client.set_terminated, self.run_id, status)
