"""What a trainer is shown, what it answers, and the durable record of its answers.

At the end of each episode the training loop offers every agent's trajectory (:class:`Offer`) to the
trainer and later polls for :class:`Decision` objects; accepted trajectories go to the self-imitation pool.
Training never waits for a person: :meth:`Judge.poll` never blocks, and an asynchronous judge
(:class:`QueuedJudge`) keeps at most ``max_pending`` offers waiting, dropping the oldest or blocking
``offer`` when full. Every offer gets exactly one decision, possibly ``accepted=None`` (no answer).
"""

from __future__ import annotations

import json
import os
import threading
import warnings
from collections import deque
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from magaisil.data.demos import DemoStore
from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.judges.pace import Pace
from magaisil.training import interrupt

ON_FULL = ("drop_oldest", "wait")
WAIT_POLL_S = 0.2  # how often a judge waiting for room (on_full="wait") looks for a stop request


def stop_requested() -> bool:
    """Whether the job was asked to stop (Ctrl-C, SIGTERM: :mod:`magaisil.training.interrupt`). A judge
    waiting for room (``on_full="wait"``) then stops waiting and takes the offer over its limit, so that the
    training loop reaches the batch's end, checkpoints and exits as it does otherwise."""
    return interrupt.requested() is not None


@dataclass
class Offer:
    """One agent's trajectory of one finished episode, with the demonstrations it is compared against."""

    offer_id: int
    episode: int
    agent: str
    group: str
    trajectory: AgentTrajectory
    end_reason: str
    success: bool
    demo_return: float  # mean evaluation return of the group's current demonstrations
    demo_eval_rewards: list[np.ndarray]  # per-step evaluation rewards of those demonstrations
    plot_path: str | None = None


@dataclass
class Decision:
    """The trainer's answer to one offer; ``accepted=None`` means no answer (skip, timeout, dropped)."""

    offer_id: int
    episode: int
    agent: str
    group: str
    accepted: bool | None
    # Who answered: "simulated", "console", "browser"; or why there is no answer: "timeout", "eof",
    # "dropped" (queue full), "closed" (training ended first), "error" (the judge's worker failed); or what
    # the offer desk decided without asking (magaisil.judges.asking): "unseen" (a failed episode, rejected
    # without being shown), "not_asked" (left out by the query budget's selector).
    source: str
    # Wall-clock times (Unix seconds) at which a person was shown the offer and answered it; None where
    # nobody looked (simulated trainer, desk decisions, drops). Logs written before these existed lack them.
    shown_at: float | None = None
    answered_at: float | None = None

    @classmethod
    def for_offer(
        cls,
        offer: Offer,
        accepted: bool | None,
        source: str,
        shown_at: float | None = None,
        answered_at: float | None = None,
    ) -> Decision:
        return cls(
            offer.offer_id, offer.episode, offer.agent, offer.group, accepted, source, shown_at, answered_at
        )


def make_offers(
    episode: Episode, store: DemoStore, first_offer_id: int, plot_path: str | None = None
) -> list[Offer]:
    """One offer per agent of ``episode`` (ids ``first_offer_id, first_offer_id + 1, ...`` in agent order)."""
    return [
        Offer(
            offer_id=first_offer_id + i,
            episode=episode.episode,
            agent=name,
            group=traj.group,
            trajectory=traj,
            end_reason=episode.end_reason,
            success=episode.success,
            demo_return=store.mean_episode_return(traj.group),
            demo_eval_rewards=store.episode_reward_arrays(traj.group),
            plot_path=plot_path,
        )
        for i, (name, traj) in enumerate(episode.agents.items())
    ]


_DECISION_FIELDS = [f.name for f in fields(Decision)]
_OPTIONAL_FIELDS = {"shown_at", "answered_at"}  # absent from logs written before they existed
_REQUIRED_FIELDS = [f for f in _DECISION_FIELDS if f not in _OPTIONAL_FIELDS]


class DecisionLog:
    """Append-only JSON-lines record of decisions, durable before training acts on them.

    A crash in the middle of a write can leave a torn last line (no trailing newline, not valid JSON): it is
    ignored with a warning on :meth:`read`, and cut off when the log is reopened so appends stay valid. Any
    other unreadable line means the file was edited or damaged, and raises naming the file and line.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._repair()

    def _repair(self) -> None:
        if not self.path.is_file():
            return
        data = self.path.read_bytes()
        if not data or data.endswith(b"\n"):
            return
        cut = data.rfind(b"\n") + 1
        try:
            json.loads(data[cut:])
        except ValueError:
            warnings.warn(
                f"{self.path}: removing a torn last line left by an interrupted write", stacklevel=3
            )
            with self.path.open("r+b") as f:
                f.truncate(cut)
            return
        with self.path.open("ab") as f:
            f.write(b"\n")

    def append(self, decisions: list[Decision]) -> None:
        """Write, flush and fsync ``decisions``."""
        if not decisions:
            return
        with self.path.open("a", encoding="utf-8") as f:
            for decision in decisions:
                f.write(json.dumps(asdict(decision)) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def truncate(self, keep_below_offer_id: int) -> None:
        """Keep only the decisions on offers ``< keep_below_offer_id`` (atomically: temp file + rename).

        A resumed run regenerates the offers made after its checkpoint; a judge that re-decides them
        (:attr:`Judge.replays_log_on_resume` false) must not find its old answers still in the log.
        """
        kept = [d for d in self.read() if d.offer_id < keep_below_offer_id]
        tmp = self.path.with_name(self.path.name + ".tmp")
        with tmp.open("w", encoding="utf-8") as f:
            f.write("".join(json.dumps(asdict(d)) + "\n" for d in kept))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)

    def read(self) -> list[Decision]:
        """All decisions in the file, in write order."""
        if not self.path.is_file():
            return []
        text = self.path.read_text(encoding="utf-8")
        lines = text.split("\n")
        torn = lines.pop()  # "" when the file ends with a newline
        decisions = [self._parse(line, number) for number, line in enumerate(lines, start=1)]
        if torn:
            try:
                decisions.append(self._parse(torn, len(lines) + 1))
            except ValueError:
                warnings.warn(f"{self.path}: ignoring a torn last line {len(lines) + 1}", stacklevel=2)
        return decisions

    def _parse(self, line: str, number: int) -> Decision:
        try:
            obj = json.loads(line)
        except ValueError as err:
            raise ValueError(f"{self.path} line {number}: not valid JSON ({err})") from err
        if (
            not isinstance(obj, dict)
            or not set(_REQUIRED_FIELDS) <= set(obj)
            or not set(obj) <= set(_DECISION_FIELDS)
        ):
            raise ValueError(f"{self.path} line {number}: expected an object with keys {_DECISION_FIELDS}")
        if obj["accepted"] not in (True, False, None):
            raise ValueError(f"{self.path} line {number}: accepted must be true, false or null")
        return Decision(**obj)


class Judge:
    """A trainer: takes offers, hands back decisions when ready; never blocks in :meth:`poll`."""

    # When decisions reach the decision log: at poll (instant, reproducible judges) or as soon as they
    # are made (a person's answers, which a crash before the next poll must not lose).
    log_on_poll: ClassVar[bool] = True
    # Whether offers are shown with a plot of the episode (a person looks at it; a simulated one does not).
    wants_plots: ClassVar[bool] = True
    # After a resume, whether the logged answers are applied instead of asking again (a person must not be
    # asked twice), or cut from the log and re-decided (a judge whose answers follow from checkpointed state).
    replays_log_on_resume: ClassVar[bool] = True
    # Whether the trainer is shown the evaluation returns (the paper's test metric). A person judges by eye
    # (trajectories, time series) unless they ask for them (trainer.show_returns=true); the simulated trainer
    # reads returns directly and sees no plot.
    show_returns: bool = False

    def __init__(self, *, decision_log: str | Path | None = None) -> None:
        self.decision_log = DecisionLog(decision_log) if decision_log is not None else None
        self._lock = threading.Condition()
        self._ready: list[Decision] = []
        self.pace = Pace()  # what this judge has decided so far, by source

    def offer(self, offers: list[Offer]) -> None:
        """Hand over the trajectories of one finished episode."""
        raise NotImplementedError

    def poll(self) -> list[Decision]:
        """Decisions made since the last poll, already written to the decision log."""
        with self._lock:
            ready, self._ready = self._ready, []
        if self.decision_log is not None and self.log_on_poll:
            self.decision_log.append(ready)
        return ready

    def pending(self) -> int:
        """Offers whose decision has not been returned by :meth:`poll` yet."""
        with self._lock:
            return len(self._ready)

    def close(self) -> None:
        """Stop taking offers; decisions still owed become available to a last :meth:`poll`."""

    def notice(self, text: str) -> None:
        """One line for the person judging (above the progress bar); nobody reads it by default (the
        simulated trainer)."""

    def report_progress(self, status: dict[str, Any]) -> None:
        """Training's progress after each batch (episodes, pool fill, swaps, learning curve) for judges
        that show it to the person; ignored by default."""

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Nothing to restore by default."""

    def __enter__(self) -> Judge:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class QueuedJudge(Judge):
    """A judge whose decisions come from a background thread, one offer at a time.

    ``max_pending`` bounds the offers waiting to be shown (the one being judged is not counted). When the
    queue is full, ``on_full="drop_oldest"`` drops the oldest waiting offer, reported as
    ``Decision(accepted=None, source="dropped")``; ``on_full="wait"`` makes :meth:`offer` block until the
    worker takes the next offer, or until a stop is requested (:func:`stop_requested`). Offers still
    waiting at :meth:`close` are reported with source "closed". The queue itself is not checkpointed:
    after a resume the offer desk (:mod:`magaisil.judges.desk`) offers the checkpoint's pending offers
    again. Each decision is written to the decision log the moment it is made, so an answer given just
    before a crash is applied on resume instead of being asked for again.
    """

    log_on_poll: ClassVar[bool] = False

    def __init__(
        self, *, max_pending: int = 16, on_full: str = "drop_oldest", decision_log: str | Path | None = None
    ) -> None:
        if not isinstance(max_pending, int) or max_pending < 1:
            raise ValueError(
                f"{type(self).__name__}: max_pending must be a positive int, got {max_pending!r}"
            )
        if on_full not in ON_FULL:
            raise ValueError(
                f"{type(self).__name__}: on_full must be one of {list(ON_FULL)}, got {on_full!r}"
            )
        super().__init__(decision_log=decision_log)
        self.max_pending = max_pending
        self.on_full = on_full
        self._queue: deque[Offer] = deque()
        self._busy = 0
        self._closed = False
        self._error: BaseException | None = None
        self._worker = threading.Thread(target=self._run, name=f"{type(self).__name__}-worker", daemon=True)
        self._worker.start()

    def _decide(self, offer: Offer) -> Decision:
        """Judge one offer (runs in the worker thread; may take long)."""
        raise NotImplementedError

    def _interrupt(self) -> None:
        """Wake a :meth:`_decide` that is waiting, so that :meth:`close` returns promptly."""

    def offer(self, offers: list[Offer]) -> None:
        with self._lock:
            self._raise_worker_error()
            for item in offers:
                while len(self._queue) >= self.max_pending:
                    if self._closed:
                        raise RuntimeError(f"{type(self).__name__} is closed")
                    if self.on_full == "drop_oldest":
                        self._emit(Decision.for_offer(self._queue.popleft(), None, "dropped"))
                    elif stop_requested():
                        break
                    else:
                        self._lock.wait(timeout=WAIT_POLL_S)
                        self._raise_worker_error()
                if self._closed:
                    raise RuntimeError(f"{type(self).__name__} is closed")
                self._queue.append(item)
                self._lock.notify_all()

    def _run(self) -> None:
        while True:
            with self._lock:
                while not self._queue and not self._closed:
                    self._lock.wait()
                if self._closed:
                    return
                item = self._queue.popleft()
                self._busy = 1
                self._lock.notify_all()  # room for a waiting offer()
            try:
                decision = self._decide(item)
            except BaseException as err:  # surfaced in poll()/offer(), never swallowed
                decision, self._error = Decision.for_offer(item, None, "error"), err
            with self._lock:
                try:
                    self._emit(decision)
                except BaseException as err:  # the log could not be written: surfaced, never dropped
                    self._error = err
                self._busy = 0
                self._lock.notify_all()
                if self._error is not None:
                    return

    def _emit(self, decision: Decision) -> None:
        """Log ``decision`` durably, then hand it to the next :meth:`poll` (call with the lock held)."""
        if self.decision_log is not None:
            self.decision_log.append([decision])
        self._ready.append(decision)
        self.pace.add([decision])
        self._announce(decision)

    def _announce(self, decision: Decision) -> None:
        """Tell the person what became of an offer (lock held, counts updated); silent by default."""

    def waiting(self) -> int:
        """Offers waiting to be shown (call with the lock held)."""
        return len(self._queue)

    def _raise_worker_error(self) -> None:
        if self._error is not None:
            raise RuntimeError(f"{type(self).__name__} worker failed: {self._error!r}") from self._error

    def poll(self) -> list[Decision]:
        self._raise_worker_error()
        return super().poll()

    def pending(self) -> int:
        with self._lock:
            return len(self._queue) + self._busy + len(self._ready)

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._lock.notify_all()
        self._interrupt()
        self._worker.join()
        with self._lock:
            while self._queue:
                self._emit(Decision.for_offer(self._queue.popleft(), None, "closed"))
