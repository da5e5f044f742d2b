"""A run's MLflow metric writes, off the training thread and on disk until they are in the store.

:class:`MetricQueue` hands each batch of metrics to the process's one writer thread and returns; the
thread writes every run's batches in the order they were queued, with the steps and timestamps they had
when queued. Not MLflow's own asynchronous logging (``synchronous=False``): it logs metric-only batches from
a thread pool, concurrently and outside the file lock that keeps a sweep's jobs from meeting "database is
locked" (``mlflow/utils/async_logging/async_logging_queue.py``, ``_submit_batch``), and a failure there is
only logged unless someone waits on the operation.

A queued batch is also a file in the run's journal (``<store>.queued/<run id>/``) until it is written, so a
job killed outright (SIGKILL, out of memory) after a checkpoint loses none of the metrics that checkpoint
counts as logged: the run's next open (its resume) writes what the journal still holds before it reads
anything. A failed write is raised, in one line, by the run's next write, flush or end.
"""

from __future__ import annotations

import atexit
import itertools
import json
import os
import queue
import sys
import threading
import time
import weakref
from collections.abc import Callable
from pathlib import Path

from mlflow.entities import Metric

_SEQUENCE = itertools.count()


class MetricsNotWritten(RuntimeError):
    """A queued metric write failed: one line naming the run, the first step lost and the cause."""


class _Writer:
    """The process's one metric-writing thread: jobs run one at a time, in the order they were queued."""

    def __init__(self) -> None:
        self._queue: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._start = threading.Lock()

    def submit(self, job: Callable[[], None]) -> None:
        with self._start:  # started on first use
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._drain, name="mlflow-writer", daemon=True)
                self._thread.start()
        self._queue.put(job)

    def _drain(self) -> None:
        while True:
            self._queue.get()()  # a job records its own failure: nothing escapes it


class Journal:
    """A run's queued batches as files, one each, removed once written (named so they sort in order)."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def add(self, metrics: list[Metric]) -> Path:
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / f"{time.time_ns():020d}-{os.getpid()}-{next(_SEQUENCE):08d}.json"
        tmp = path.with_suffix(".tmp")  # renamed when complete: a kill mid-write leaves no half batch
        tmp.write_text(json.dumps([[m.key, m.value, m.timestamp, m.step] for m in metrics]))
        tmp.replace(path)
        return path

    def pending(self) -> list[tuple[Path, list[Metric]]]:
        files = sorted(self.folder.glob("*.json")) if self.folder.is_dir() else []
        return [(p, [Metric(*row) for row in json.loads(p.read_text())]) for p in files]


class MetricQueue:
    """One run's metric writes: queued for the writer thread (journaled) where a journal folder is given,
    else written before :meth:`put` returns."""

    def __init__(
        self, write: Callable[[list[Metric]], None], run_id: str, journal: Path | None, asynchronous: bool
    ) -> None:
        self._write, self.run_id = write, run_id
        self.journal = Journal(journal / run_id) if journal is not None and asynchronous else None
        self._pending = 0  # batches queued and not yet written
        self._done = threading.Condition()
        self._error: MetricsNotWritten | None = None  # a queued write's failure: raised from then on
        self.reported = False  # whether a caller has seen it (the run's end then marks it FAILED quietly)
        _QUEUES.add(self)

    def replay(self) -> int:
        """Write what a killed job of this run left in the journal (a resume, before it reads); how many."""
        if self.journal is None:
            return 0
        written = 0
        for path, metrics in self.journal.pending():
            self._write(metrics)  # a crash mid-replay writes a batch twice: the store keeps one copy
            path.unlink()
            written += len(metrics)
        return written

    def put(self, metrics: list[Metric]) -> None:
        if self._error is not None:
            self.flush()  # raises it
        if self.journal is None:
            self._write(metrics)
            return
        path = self.journal.add(metrics)
        with self._done:
            self._pending += 1
        _WRITER.submit(lambda: self._job(path, metrics))

    def _job(self, path: Path, metrics: list[Metric]) -> None:
        try:
            if self._error is None:  # after a failure the journal keeps the rest for the next open
                self._write(metrics)
                path.unlink()
        except BaseException as err:
            first = f"step {metrics[0].step}" if metrics else "an empty batch"
            self._error = MetricsNotWritten(
                f"MLflow metrics of run {self.run_id} from {first} on not written: {err!r}"
            )
            self._error.__cause__ = err
        finally:
            with self._done:
                self._pending -= 1
                self._done.notify_all()

    def flush(self) -> None:
        """Wait until the queued batches are written; a queued write's failure is raised here and at every
        later call (nothing after it is written in this process: the journal keeps it for the next open)."""
        with self._done:
            while self._pending:
                self._done.wait()
        if self._error is not None:
            self.reported = True
            raise self._error


_WRITER = _Writer()
_QUEUES: weakref.WeakSet[MetricQueue] = weakref.WeakSet()  # the live ones, flushed at interpreter exit


def _reset_after_fork() -> None:
    """A forked child starts with no writer and nothing queued: the parent writes what it had queued."""
    global _WRITER
    _WRITER = _Writer()
    for q in list(_QUEUES):
        q._pending, q._done = 0, threading.Condition()


def _flush_all() -> None:
    for q in list(_QUEUES):
        seen = q.reported
        try:
            q.flush()
        except MetricsNotWritten as err:  # at exit there is no caller left to raise to: say it in one line
            if not seen:
                print(f"magaisil: {err}", file=sys.stderr)


os.register_at_fork(after_in_child=_reset_after_fork)
atexit.register(_flush_all)
