"""What a trainer is shown, what it answers, and the durable record of its answers.

At the end of each episode the training loop offers every agent's trajectory (:class:`Offer`) to the
trainer and later polls for :class:`Decision` objects; accepted trajectories go to the self-imitation pool.
Training never waits for a person: :meth:`Judge.poll` never blocks, and an asynchronous judge
(:class:`QueuedJudge`) keeps at most ``max_pending`` offers waiting, dropping the oldest or blocking
``offer`` when full. Every offer gets exactly one decision, possibly ``accepted=None`` (no answer).
:class:`Decision` and :class:`DecisionLog` live in :mod:`magaisil.judges.records` (imported from here too).
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.judges.pace import ON_FULL, Pace, Presence, check_on_full, when_full
from magaisil.judges.records import Decision, DecisionLog
from magaisil.training import interrupt

if TYPE_CHECKING:  # the store's type only: the judges load without torch or tensordict
    from magaisil.data.demos import DemoStore

__all__ = ["ON_FULL", "Decision", "DecisionLog", "Judge", "Offer", "QueuedJudge", "make_offers"]

AWAY_S = 60.0  # a person silent this long has stepped away: a paced full queue drops (conf/trainer/*.yaml)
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
    # An audited offer (magaisil.judges.learned): the learned judge's P(accept), which the trainer's answer
    # is compared with. Never shown to the trainer (it would lead the answer); None on every other offer.
    audit: float | None = None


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
    # Whether asking this judge costs nobody's time (the simulated trainer): the learned judge's audits are
    # then compared with :meth:`answer_now` outside the query budget, and its decision stands; a person's
    # audits are questions like any other, spend the budget, and their answer is the one applied.
    audits_free: ClassVar[bool] = False

    def __init__(self, *, decision_log: str | Path | None = None) -> None:
        self.decision_log = DecisionLog(decision_log) if decision_log is not None else None
        self._lock = threading.Condition()
        self._ready: list[Decision] = []
        self.pace = Pace()  # what this judge has decided so far, by source

    def offer(self, offers: list[Offer]) -> None:
        """Hand over the trajectories of one finished episode."""
        raise NotImplementedError

    def answer_now(self, offer: Offer) -> Decision:
        """The answer to ``offer`` at once, neither logged nor returned by :meth:`poll` (an audit's
        reference); only judges with :attr:`audits_free` give one."""
        raise NotImplementedError(f"{type(self).__name__} cannot answer at once (audits_free is false)")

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

    def observe(self, decisions: list[Decision]) -> None:
        """Decisions the offer desk made on its own (the learned judge's), for judges that list them beside
        the person's (the review page); ignored by default."""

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
    queue is full, :func:`~magaisil.judges.pace.when_full` says what happens: drop the oldest waiting offer,
    reported as ``Decision(accepted=None, source="dropped")``, or make :meth:`offer` block until the worker
    takes the next offer, or until a stop is requested (:func:`stop_requested`). ``on_full="pace"`` waits
    while the person answers (an answer less than ``away_s`` ago) and drops once they are away. Offers still
    waiting at :meth:`close` are reported with source "closed". The queue itself is not checkpointed:
    after a resume the offer desk (:mod:`magaisil.judges.desk`) offers the checkpoint's pending offers
    again. Each decision is written to the decision log the moment it is made, so an answer given just
    before a crash is applied on resume instead of being asked for again.
    """

    log_on_poll: ClassVar[bool] = False

    # The source of the decisions a person gives (a skip included): each marks the person as present.
    source: ClassVar[str] = ""

    def __init__(
        self,
        *,
        max_pending: int = 16,
        on_full: str = "pace",
        away_s: float = AWAY_S,
        decision_log: str | Path | None = None,
    ) -> None:
        if not isinstance(max_pending, int) or max_pending < 1:
            raise ValueError(
                f"{type(self).__name__}: max_pending must be a positive int, got {max_pending!r}"
            )
        check_on_full(type(self).__name__, on_full)
        self.presence = Presence(away_s)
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
                    if when_full(self.on_full, self.presence) == "drop":
                        self._emit(Decision.for_offer(self._queue.popleft(), None, "dropped"))
                    elif stop_requested():
                        break
                    else:
                        self._waits()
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
                self.presence.shown()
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
        if decision.source == self.source:
            self.presence.answered()
        self._announce(decision)

    def _announce(self, decision: Decision) -> None:
        """Tell the person what became of an offer (lock held, counts updated); silent by default."""

    def _waits(self) -> None:
        """Training is about to wait for room in the queue (lock held); silent by default."""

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
