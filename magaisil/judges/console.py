"""A person at the terminal judges each agent's trajectory while training goes on.

A background thread shows one offer at a time and waits up to ``timeout_s`` for a key of
:mod:`magaisil.judges.keys` (``a`` accept, ``r`` reject, ``s`` skip: the review page's keys). Everything is
printed through ``tqdm.write``, which lifts the training loop's progress bar, prints whole lines above it
and draws the bar again below: the question stays on screen while the bar moves on, instead of being
overwritten by its next redraw. Lines are read by a second thread, so an answer typed ahead is used for the
next prompt; after a timeout, lines typed before the next prompt are discarded as late answers to the old
one. By default the person sees what the paper's trainer judges from (the trajectory's plot and its
distances); the evaluation return, the paper's test metric, only with ``show_returns=True``.
"""

from __future__ import annotations

import queue
import sys
import threading
import time
from pathlib import Path
from typing import TextIO

import numpy as np
from tqdm import tqdm

from magaisil.judges.base import AWAY_S, Decision, Offer, QueuedJudge
from magaisil.judges.keys import CHOICES, key_list, parse_answer

_EOF = object()
_CLOSE = object()
OUTCOME = {True: "accepted", False: "rejected", None: "skipped"}


def describe(offer: Offer, show_returns: bool = False) -> str:
    """What the person reads about one offer: the episode's end, its distances, its plot's path, and its
    evaluation return against the demonstrations' only when ``show_returns``."""
    traj = offer.trajectory
    facts = [f"{traj.length} steps", f"ended: {offer.end_reason}"]
    if traj.length:
        facts.append(f"closest wall {float(np.min(traj.wall_distance)):.1f} m")
        if traj.leader_distance is not None:
            facts.append(f"mean distance to leader {float(np.mean(traj.leader_distance)):.1f} m")
        if traj.heading_deviation is not None:
            deviation = float(np.degrees(np.max(np.abs(traj.heading_deviation))))
            facts.append(f"max heading deviation {deviation:.0f} deg")
    lines = [f"[trainer] episode {offer.episode}, {offer.agent} ({offer.group}): {', '.join(facts)}"]
    if show_returns:
        diff = traj.eval_return - offer.demo_return
        lines.append(
            f"          evaluation return {traj.eval_return:.2f} vs demonstrations {offer.demo_return:.2f} "
            f"({diff:+.2f})"
        )
    if offer.plot_path:
        lines.append(
            f"          plot (trajectory and time series against the demonstrations): {offer.plot_path}"
        )
    return "\n".join(lines)


class ConsoleJudge(QueuedJudge):
    """Prompts on ``output_stream`` and reads answers from ``input_stream`` (stdout/stdin by default)."""

    source = "console"

    def __init__(
        self,
        timeout_s: float = 30.0,
        max_pending: int = 16,
        on_full: str = "pace",
        away_s: float = AWAY_S,
        show_returns: bool = False,
        input_stream: TextIO | None = None,
        output_stream: TextIO | None = None,
        decision_log: str | Path | None = None,
    ) -> None:
        if isinstance(timeout_s, bool) or not isinstance(timeout_s, (int, float)) or not timeout_s > 0:
            raise ValueError(f"ConsoleJudge: timeout_s must be a number > 0, got {timeout_s!r}")
        if not isinstance(show_returns, bool):
            raise ValueError(f"ConsoleJudge: show_returns must be true or false, got {show_returns!r}")
        self.timeout_s = float(timeout_s)
        self.show_returns = show_returns
        self._in = input_stream if input_stream is not None else sys.stdin
        self._out = output_stream if output_stream is not None else sys.stdout
        self._lines: queue.Queue = queue.Queue()
        self._stale = False
        self._told_waiting = False  # the one line saying that training waits for the person
        super().__init__(max_pending=max_pending, on_full=on_full, away_s=away_s, decision_log=decision_log)
        self._reader = threading.Thread(target=self._read_lines, name="ConsoleJudge-reader", daemon=True)
        self._reader.start()  # after validation, so a rejected config never consumes stdin

    def _read_lines(self) -> None:
        try:
            for line in iter(self._in.readline, ""):
                self._lines.put(line.strip())
        except (OSError, ValueError):  # a closed or unreadable stream is the end of input
            pass
        self._lines.put(_EOF)

    def _interrupt(self) -> None:
        self._lines.put(_CLOSE)

    def _say(self, text: str) -> None:
        """Whole lines above the progress bar (tqdm clears it, prints, draws it again)."""
        tqdm.write(text, file=self._out)
        self._out.flush()

    def notice(self, text: str) -> None:
        self._say(text)

    def summary(self, offer: Offer) -> str:
        """What the person sees about one offer."""
        return describe(offer, self.show_returns)

    def prompt(self, offer: Offer) -> str:
        """The question, with its keys, on one line."""
        return (
            f"[trainer] accept {offer.agent} of episode {offer.episode}? {key_list()} "
            f"(then Enter; {self.timeout_s:g} s)"
        )

    def _announce(self, decision: Decision) -> None:
        """One line per answer, timeout and drop, each with the session's counts: a drop is never silent."""
        what = f"{decision.agent} of episode {decision.episode}"
        if decision.source == self.source:
            text = f"[trainer] {what}: {OUTCOME[decision.accepted]}"
        elif decision.source == "timeout":
            text = f"[trainer] no answer for {what}: skipped"
        elif decision.source == "dropped":
            text = f"[trainer] queue full ({self.max_pending} waiting): {what} dropped unseen"
        else:
            return
        self._say(f"{text} ({self.pace.text(self.waiting())})")

    def _waits(self) -> None:
        """Said once: the bar stands still because training waits for the person, and for how long."""
        if self._told_waiting:
            return
        self._told_waiting = True
        until = (
            f"; after {self.presence.away_s:g} s without an answer it drops the oldest instead"
            if self.on_full == "pace"
            else ""
        )
        self._say(
            f"[trainer] queue full ({self.max_pending} waiting): training waits for your answers "
            f"(trainer.on_full={self.on_full}{until})"
        )

    def _drain_stale(self) -> None:
        eof = False
        while True:
            try:
                line = self._lines.get_nowait()
            except queue.Empty:
                break
            eof = eof or line is _EOF
            if line is _CLOSE:
                self._lines.put(_CLOSE)
                break
        if eof:
            self._lines.put(_EOF)

    def _decide(self, offer: Offer) -> Decision:
        if self._stale:
            self._drain_stale()
            self._stale = False
        prompt = self.prompt(offer)
        self._say(f"{self.summary(offer)}\n{prompt}")
        shown_at = time.time()
        deadline = time.monotonic() + self.timeout_s
        while True:
            remaining = deadline - time.monotonic()
            try:
                if remaining <= 0:
                    raise queue.Empty
                line = self._lines.get(timeout=remaining)
            except queue.Empty:
                self._stale = True
                return Decision.for_offer(offer, None, "timeout", shown_at=shown_at)
            if line is _EOF:
                self._lines.put(_EOF)  # every later prompt sees the end of input too
                return Decision.for_offer(offer, None, "eof", shown_at=shown_at)
            if line is _CLOSE:
                return Decision.for_offer(offer, None, "closed", shown_at=shown_at)
            choice = parse_answer(line)
            if choice is not None:
                return Decision.for_offer(offer, CHOICES[choice], self.source, shown_at, time.time())
            self._say(f"[trainer] {line!r} is not a key; the keys are: {key_list()}\n{prompt}")
