"""A person judges each episode's agents on a local web page while training goes on.

The page (see :mod:`magaisil.judges.browser.server`; its HTTP API in ``docs/review_page_api.md``) shows
the ``show_at_once`` oldest waiting episodes side by side, each agent with its own accept / reject / skip
key, so a person judges several trajectories against the demonstration in one look, with one key press
each. Offers queue while the person thinks (the queue's state: :mod:`magaisil.judges.browser.queue`).
The episodes on screen are never dropped and do not count towards ``max_pending``; when the episodes
behind them hold ``max_pending`` offers, the console's rule (:func:`~magaisil.judges.pace.when_full`) either
drops the oldest waiting episode whole (``source="dropped"``) or makes :meth:`offer` block, so training
waits until the person catches up: ``on_full="pace"`` waits while the person answers and drops once they
have been silent for ``away_s``. An episode is never split, so one episode with more agents than
``max_pending`` still waits whole. Each decision records when its episode came on screen and when it was
answered (``shown_at``, ``answered_at``), so a session's workload can be reported in minutes.

A decision is written to the decision log (fsync) before the page is told it was taken and before
training can :meth:`poll` it: a crash right after a click loses nothing, and since the judge remembers
every offer it has settled, pressing twice, reloading or a stale tab cannot label an offer twice.
Decisions made up at :meth:`close` (``source="closed"``) are not logged: they say nothing about the
trajectory, and leaving them out lets a resumed run offer those trajectories again.

By default the page shows what the paper's trainer judges from: the trajectories in the pipe and the time
series against the current demonstrations (the offer's plot), the pool and the decisions. Evaluation
returns, their difference to the demonstrations' and the learning curve are the paper's test metric, which
the method exists to do without: they are shown only with ``show_returns=True``.
"""

from __future__ import annotations

import logging
import secrets
import socket
import threading
import time
from collections import Counter, deque
from dataclasses import asdict
from pathlib import Path
from typing import Any

from tqdm import tqdm

from magaisil.judges.base import AWAY_S, WAIT_POLL_S, Decision, Judge, Offer, stop_requested
from magaisil.judges.browser.arguments import check_page_arguments
from magaisil.judges.browser.queue import ReviewQueue, by_episode
from magaisil.judges.browser.server import ReviewServer, create_app, is_loopback
from magaisil.judges.browser.views import agent_facts, draw_curves, episode_view, json_safe, outcome
from magaisil.judges.keys import CHOICES
from magaisil.judges.pace import Presence, when_full

log = logging.getLogger(__name__)

HISTORY_SHOWN = 15  # recent decisions listed on the page
CURVE_MIN_INTERVAL_S = 5.0  # the learning curve is redrawn at most this often
RETURN_FIGURES = ("learning_curve", "demo_returns")  # progress items kept only with show_returns


class BrowserJudge(Judge):
    """Serves the review page on ``http://host:port/?token=...`` from construction until :meth:`close`.

    ``port=0`` picks a free port; ``token=None`` draws a random one (URL-safe, >= 16 characters when given).
    Binding to anything but a loopback address needs ``allow_remote=True`` and logs a warning. ``timeout_s``
    (None: wait for the person) turns the episode on screen into no-answer decisions (``source="timeout"``)
    after that many seconds. Plot images are served only from ``offers_dir`` (default: ``offers`` beside
    the decision log, where the training loop draws them). ``show_returns`` adds the evaluation figures.
    ``show_at_once`` episodes are on screen together.
    """

    source = "browser"
    log_on_poll = False  # each decision is logged (fsynced) before it is applied, in the request

    check_arguments = staticmethod(check_page_arguments)

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 0,
        token: str | None = None,
        allow_remote: bool = False,
        max_pending: int = 16,
        on_full: str = "pace",
        away_s: float = AWAY_S,
        timeout_s: float | None = None,
        show_returns: bool = False,
        offers_dir: str | Path | None = None,
        show_at_once: int = 4,
        decision_log: str | Path | None = None,
    ) -> None:
        self.check_arguments(
            host=host,
            port=port,
            token=token,
            allow_remote=allow_remote,
            max_pending=max_pending,
            on_full=on_full,
            away_s=away_s,
            timeout_s=timeout_s,
            show_returns=show_returns,
            show_at_once=show_at_once,
        )
        self.presence = Presence(away_s)
        super().__init__(decision_log=decision_log)
        self.host, self.max_pending, self.on_full = host, max_pending, on_full
        self.show_at_once = show_at_once
        self.timeout_s = None if timeout_s is None else float(timeout_s)
        self.show_returns = show_returns
        self.token = str(token) if token is not None else secrets.token_urlsafe(24)
        if offers_dir is not None:
            self.offers_dir: Path | None = Path(offers_dir).resolve()
        elif decision_log is not None:
            self.offers_dir = (Path(decision_log).parent / "offers").resolve()
        else:
            self.offers_dir = None

        self._queue = ReviewQueue(show_at_once, max_pending, self.timeout_s)
        self._history: deque[Decision] = deque(maxlen=HISTORY_SHOWN)
        self._counts: Counter[str] = Counter()
        self._closed = False
        self._offer_waiting = False  # training is blocked in offer() (on_full wait, or pace while answered)
        self._version = 0  # bumped on every change the page shows
        self._progress: dict[str, Any] | None = None
        self._progress_version = 0
        self._curve_lock = threading.Lock()
        self._curve: tuple[int, float, bytes | None] = (-1, 0.0, None)  # (progress version, drawn at, png)
        self._unserved_warned = False

        self.app = create_app(self)  # the Flask app; its test_client() reaches the judge without a socket
        self._server = ReviewServer(self.app, host, port)
        self.port = self._server.port
        shown = socket.gethostname() if host in ("0.0.0.0", "::", "") else host
        shown = f"[{shown}]" if ":" in shown else shown
        self.url = f"http://{shown}:{self.port}/?token={self.token}"
        if allow_remote and not is_loopback(host):
            log.warning(
                "review page bound to %s, reachable from the network: anyone with the token can label "
                "trajectories, and plain HTTP shows the token to anyone on the path",
                host,
            )
        self._server.start()
        policy = {
            "drop_oldest": "drops the oldest waiting episode",
            "wait": "waits until you decide",
            "pace": f"waits while you answer (drops the oldest after {self.presence.away_s:g} s without one)",
        }[on_full]
        print(f"[trainer] review page: {self.url}", flush=True)
        log.info(
            "review page at %s; when %d offers wait behind the episodes on screen, training %s",
            self.url,
            max_pending,
            policy,
        )
        if is_loopback(host):
            log.info(
                "from another machine: ssh -N -L %d:127.0.0.1:%d <this host>, then open the address there",
                self.port,
                self.port,
            )

    # ------------------------------------------------------------------------------------ Judge protocol
    def offer(self, offers: list[Offer]) -> None:
        with self._lock:
            self._check_open()
            self._expire()
            for episode, items in by_episode(offers):
                fresh, repeats = self._queue.sort(items)
                self._ready.extend(repeats)  # asked again: the same answer, nothing re-logged
                if not fresh:
                    continue
                self._make_room(episode, len(fresh))
                self._queue.add(fresh, [agent_facts(item, self.show_returns) for item in fresh])
                self.presence.shown()  # the first episode is on screen at once
                if self.offers_dir is None and not self._unserved_warned and any(i.plot_path for i in fresh):
                    self._unserved_warned = True
                    log.warning("review page: offers have plots but no offers_dir is set; none are shown")
                self._changed()

    def poll(self) -> list[Decision]:
        """Decisions settled since the last poll; each was logged when it was made."""
        with self._lock:
            self._expire()
            ready, self._ready = self._ready, []
        return ready

    def pending(self) -> int:
        with self._lock:
            return len(self._queue.pending) + len(self._ready)

    def close(self) -> None:
        """Stop the server; offers still waiting come back from the next poll as ``source="closed"``."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._settle(self._queue.unanswered("closed"), write=False)
            self._lock.notify_all()
        self._server.stop()

    def notice(self, text: str) -> None:
        """A line on the console training runs in (above its progress bar)."""
        tqdm.write(text)

    def observe(self, decisions: list[Decision]) -> None:
        """The learned judge's decisions, listed beside the person's (not in the person's counts)."""
        with self._lock:
            self._history.extend(decisions)
            self._changed()

    def report_progress(self, status: dict[str, Any]) -> None:
        """Keep a copy of training's progress for the status panel (and, with ``show_returns``, the
        demonstrations' returns and the learning curve; without, they are not even kept)."""
        copy = {k: v for k, v in status.items() if k not in RETURN_FIGURES}
        curves = status.get("learning_curve", {}) if self.show_returns else {}
        copy["learning_curve"] = {a: list(v) for a, v in curves.items()}
        if self.show_returns and "demo_returns" in status:
            copy["demo_returns"] = dict(status["demo_returns"])
        with self._lock:
            self._progress = copy
            self._progress_version += 1
            self._changed()

    # --------------------------------------------------------------------------------- used by the server
    @property
    def closed(self) -> bool:
        return self._closed

    def decide(self, offer_id: int, choice: str) -> tuple[int, dict[str, Any]]:
        """Settle one offer from the page: ``(200, ...)`` once; ``(409, message)`` if it is not pending."""
        accepted = CHOICES[choice]
        with self._lock:
            self._expire()
            if self._closed:
                return 409, {"error": "closed", "message": "Training has ended; no more decisions are taken."}
            offer = self._queue.pending.get(offer_id)
            if offer is None:
                prior = self._queue.decided.get(offer_id)
                if prior is None:
                    return 409, {
                        "error": "not_pending",
                        "message": f"Offer {offer_id} is not waiting for a decision in this run "
                        f"(it may have been decided before a restart); nothing changed.",
                    }
                return 409, {
                    "error": "already_decided",
                    "message": f"{prior.agent} of episode {prior.episode} was already {outcome(prior)} "
                    f"({prior.source}); nothing changed.",
                    "decision": asdict(prior),
                }
            shown_at = self._queue.shown_at(offer.episode)
            decision = Decision.for_offer(offer, accepted, self.source, shown_at, time.time())
            self._settle([decision])
            return 200, {"decision": asdict(decision), "outcome": outcome(decision)}

    def plot_file(self, offer_id: int) -> Path | None:
        """The PNG of an offer of the episode on screen or waiting, only if it lies inside ``offers_dir``."""
        with self._lock:
            plot = self._queue.plots.get(offer_id)
        if plot is None or self.offers_dir is None:
            return None
        path = Path(plot).resolve()
        if path.suffix.lower() == ".png" and path.is_relative_to(self.offers_dir) and path.is_file():
            return path
        return None

    def snapshot(self) -> dict[str, Any]:
        """Everything the page shows, as JSON-ready data: ``shown`` holds the episodes on screen, oldest
        first (``head`` is the first of them)."""
        with self._lock:
            self._expire()
            q = self._queue
            shown = [
                episode_view(q.episodes[e], q.facts, q.decided, self.offers_dir, q.time_left(e))
                for e in q.shown
            ]
            progress = None
            if self._progress is not None:
                progress = {k: v for k, v in self._progress.items() if k != "learning_curve"}
                progress["has_curve"] = any(len(v) for v in self._progress["learning_curve"].values())
                # The header's count: training reports after each batch (and not at all while it waits in
                # offer()), but that batch's offers are already queued, so it counts them too.
                progress["episodes_finished"] = max(progress.get("episodes", 0), q.latest_episode + 1)
            return {
                "version": self._version,
                "closed": self._closed,
                "show_returns": self.show_returns,
                "head": shown[0] if shown else None,
                "shown": shown,
                "queue": {
                    "waiting_episodes": q.waiting_episodes(),
                    "waiting_offers": q.waiting_offers(),
                    "max_pending": self.max_pending,
                    "on_full": self.on_full,
                    "timeout_s": self.timeout_s,
                    "training_waits": self._offer_waiting,
                    "show_at_once": self.show_at_once,
                },
                "decisions": {
                    "counts": dict(self._counts),
                    "pace": self.pace.counts(len(q.pending)),
                    "recent": [asdict(d) | {"outcome": outcome(d)} for d in reversed(self._history)],
                },
                "progress": json_safe(progress),
                "curve_version": self._progress_version,
            }

    def curve_png(self) -> bytes | None:
        """The learning curve of the last report, redrawn at most every few seconds; None before any and
        always without ``show_returns``."""
        if not self.show_returns:
            return None
        with self._lock:
            version, progress = self._progress_version, self._progress
        with self._curve_lock:
            drawn_version, drawn_at, png = self._curve
            fresh = version == drawn_version or time.monotonic() - drawn_at < CURVE_MIN_INTERVAL_S
            if png is not None and fresh:
                return png
            if progress is None:
                return None
            png = draw_curves(progress)
            self._curve = (version, time.monotonic(), png)
            return png

    # ------------------------------------------------------------------------------------------ internals
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("BrowserJudge is closed")

    def _changed(self) -> None:
        self._version += 1
        self._lock.notify_all()

    def _make_room(self, episode: int, n: int) -> None:
        """Apply ``on_full`` until ``n`` more offers of ``episode`` fit behind the episodes on screen."""
        paused_at = None
        while self._queue.full_for(episode, n):
            waiting = self._queue.waiting_episodes()
            if not waiting:
                break
            if when_full(self.on_full, self.presence) == "drop":
                oldest = waiting[0]
                self._settle(self._queue.unanswered("dropped", episode=oldest))
                log.warning(
                    "review queue full (%d offers waiting): dropped episode %d unseen (on_full=%s)",
                    self.max_pending,
                    oldest,
                    self.on_full,
                )
                continue
            if stop_requested():  # Ctrl-C / SIGTERM: stop waiting, so that training checkpoints and exits
                log.info("a stop was requested: training stops waiting for the trainer")
                break
            if paused_at is None:
                paused_at = time.monotonic()
                self._offer_waiting = True
                self._changed()
                log.warning(
                    "review queue full (%d offers waiting): training waits for the trainer (on_full=%s)",
                    self.max_pending,
                    self.on_full,
                )
            self._lock.wait(timeout=WAIT_POLL_S)
            if self._closed:
                self._offer_waiting = False
                raise RuntimeError("BrowserJudge was closed while training waited for the trainer")
            self._expire()
        if paused_at is not None:
            self._offer_waiting = False
            self._changed()
            log.info("training waited %.1f s for the trainer", time.monotonic() - paused_at)

    def _expire(self) -> None:
        """Turn an episode on screen into no-answer decisions once its ``timeout_s`` has passed."""
        if not self._closed:
            self._settle(self._queue.expired())

    def _settle(self, decisions: list[Decision], write: bool = True) -> None:
        """Log (durably), then record ``decisions`` and hand them to the next poll; caller holds the lock."""
        if not decisions:
            return
        if write and self.decision_log is not None:
            self.decision_log.append(decisions)  # raises before anything changes if the disk fails
        self._queue.settle(decisions)
        self._ready.extend(decisions)
        for d in decisions:
            if d.source == self.source:
                self.presence.answered()
            if d.source != "closed":
                self._history.append(d)
                self._counts[outcome(d)] += 1
                self.pace.add([d])
        self._changed()
