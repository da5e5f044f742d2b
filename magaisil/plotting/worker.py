"""The training run's periodic figures, drawn off the training thread by one background worker.

A run saves an episode panel every ``plot_every`` episodes; drawn inline, each costs the loop a second or
more of matplotlib. :class:`PlotWorker` hands such a drawing to one worker and returns at once; the loop
waits for it only where it needs the files (before it logs the run's plots as artifacts) and at its end.
One worker, so the figures are drawn one at a time: matplotlib's Agg state (fonts, caches, pyplot) is not
safe for figures drawn in parallel, and a queue keeps the files' order and content the same as inline.

``kind``: ``"process"`` (the default: a child Python, out of the training process's GIL; the drawing's
inputs are plain dataclasses of numpy arrays, pickled across its stdin), ``"thread"`` (shares the GIL
with training, no start-up or pickling) or ``"inline"`` (draws in the caller, as before; for tests and
debugging). A drawing's failure is raised, in one line naming the file, by the next :meth:`submit` or
:meth:`wait`.

The child is a plain ``python -c`` running :func:`_serve`, not a ``multiprocessing`` spawn: a spawned child
re-runs the parent's main script, which breaks a script that trains without an ``if __name__`` guard and
loads torch into a process that only draws; a fork would copy a process that holds torch's and MLflow's
threads.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

KINDS = ("process", "thread", "inline")


class PlotFailed(RuntimeError):
    """A figure the worker was asked for was not drawn."""


def draw_episode_panel(
    path: str | Path,
    task: Any,
    episode: Any,
    *,
    reference: Any = None,
    show_returns: bool = True,
    dpi: int | None = None,
) -> Path:
    """The episode panel of :func:`~magaisil.plotting.plot_episode_panel`, saved to ``path`` (the job a
    worker runs: a module-level function, so a process worker can be sent it by name)."""
    from magaisil.plotting import DEFAULT_DPI, plot_episode_panel, save_figure

    panel = plot_episode_panel(task, episode, reference=reference, show_returns=show_returns)
    return save_figure(panel, path, dpi=dpi or DEFAULT_DPI)


def _serve() -> None:
    """The process worker: draws each ``(fn, path, args, kwargs)`` read from stdin, answers None or the
    error on stdout, until stdin closes (the parent closed it, or died). A terminal's Ctrl-C and a cluster's
    SIGTERM reach the whole process group; the training process stops gracefully on them
    (:mod:`magaisil.training.interrupt`) and ends the worker itself, so the worker ignores them."""
    for name in ("SIGINT", "SIGTERM"):
        signal.signal(getattr(signal, name), signal.SIG_IGN)
    import magaisil.plotting  # noqa: F401  (its imports while the parent sets up)

    jobs, answers = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # a drawing's prints must not land among the answers
    while True:
        try:
            fn, path, args, kwargs = pickle.load(jobs)
        except EOFError:
            return
        try:
            fn(path, *args, **kwargs)
            answer: Exception | None = None
        except Exception as err:
            answer = err
        try:
            data = pickle.dumps(answer)
        except Exception:  # an error that does not pickle: its text
            data = pickle.dumps(RuntimeError(repr(answer)))
        answers.write(data)
        answers.flush()


class _Child:
    """The process worker seen from the parent: one drawing at a time, sent and answered over pipes."""

    def __init__(self) -> None:
        root = str(Path(__file__).resolve().parents[2])  # where this package is imported from
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
        code = "from magaisil.plotting.worker import _serve; _serve()"
        self._proc = subprocess.Popen(
            [sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env
        )

    def draw(self, fn: Callable[..., Path], path: str | Path, args: tuple, kwargs: dict) -> Path:
        stdin, stdout = self._proc.stdin, self._proc.stdout
        assert stdin is not None and stdout is not None
        try:
            pickle.dump((fn, path, args, kwargs), stdin)
            stdin.flush()
            answer = pickle.load(stdout)
        except (EOFError, BrokenPipeError) as err:
            code = self._proc.wait(timeout=30)
            raise RuntimeError(f"the plot worker process exited (code {code})") from err
        if answer is not None:
            raise answer
        return Path(path)

    def close(self) -> None:
        if self._proc.stdin is not None:
            self._proc.stdin.close()
        try:
            self._proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()


class PlotWorker:
    """One background worker that draws figures in the order they were submitted."""

    def __init__(self, kind: str = "process", max_pending: int = 32, start: bool = False) -> None:
        """``max_pending``: figures queued at most; a submit past it waits for the oldest (a worker slower
        than training holds a bounded backlog of episodes, not the whole run's). ``start``: start the
        worker now (:meth:`start`), else at the first submit."""
        if kind not in KINDS:
            raise ValueError(f"plot worker kind must be one of {', '.join(KINDS)}, got {kind!r}")
        if max_pending < 1:
            raise ValueError(f"plot worker max_pending must be at least 1, got {max_pending}")
        self.kind, self.max_pending = kind, max_pending
        self._executor: ThreadPoolExecutor | None = None
        self._child: _Child | None = None
        self._pending: list[tuple[str, Future[Path]]] = []
        if start:
            self.start()

    def _start(self) -> ThreadPoolExecutor:
        """The queue: one thread that draws (``thread``) or hands each drawing to the child (``process``)."""
        if self._executor is None:
            self._executor = ThreadPoolExecutor(1, thread_name_prefix="plot-worker")
            if self.kind == "process":
                self._child = _Child()
        return self._executor

    def start(self) -> None:
        """Start the worker now (a process's imports then overlap the caller's set-up); else on first use."""
        if self.kind != "inline":
            self._start()

    def submit(self, fn: Callable[..., Path], path: str | Path, /, *args: Any, **kwargs: Any) -> None:
        """Draw ``fn(path, *args, **kwargs)`` (a module-level function that writes the figure to ``path``)
        in the worker; raises an earlier drawing's failure."""
        self._raise_failed(block=False)
        if self.kind == "inline":
            try:
                fn(path, *args, **kwargs)
            except Exception as err:
                raise PlotFailed(f"plot {path} not drawn: {err!r}") from err
            return
        while len(self._pending) >= self.max_pending:  # back-pressure: wait for the oldest figure
            self._pending[0][1].exception()
            self._raise_failed(block=False)
        executor = self._start()
        if self._child is not None:
            future = executor.submit(self._child.draw, fn, path, args, kwargs)
        else:
            future = executor.submit(fn, path, *args, **kwargs)
        self._pending.append((str(path), future))

    def wait(self) -> None:
        """Block until every submitted figure is written; raise the first failure."""
        self._raise_failed(block=True)

    def _raise_failed(self, block: bool) -> None:
        still: list[tuple[str, Future[Path]]] = []
        failure: PlotFailed | None = None
        for what, future in self._pending:
            if not block and not future.done():
                still.append((what, future))
                continue
            err = future.exception()
            if err is not None and failure is None:
                failure = PlotFailed(f"plot {what} not drawn: {err!r}")
                failure.__cause__ = err
        self._pending = still
        if failure is not None:
            raise failure

    def close(self) -> None:
        """Wait for what is queued, then stop the worker (a later submit starts a new one)."""
        try:
            self.wait()
        finally:
            if self._executor is not None:
                self._executor.shutdown(wait=True)
                self._executor = None
            if self._child is not None:
                self._child.close()
                self._child = None

    def __enter__(self) -> PlotWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
