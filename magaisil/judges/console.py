"""A person at the terminal judges each agent's trajectory while training goes on.

A background thread shows one offer at a time and waits up to ``timeout_s`` for ``y`` (accept), ``n``
(reject) or ``s`` (skip). Lines are read by a second thread, so an answer typed ahead is used for the next
prompt; after a timeout, lines typed before the next prompt are discarded as late answers to the old one.
"""

from __future__ import annotations

import queue
import sys
import threading
import time
from pathlib import Path
from typing import TextIO

from magaisil.judges.base import Decision, Offer, QueuedJudge

ANSWERS = {"y": True, "yes": True, "n": False, "no": False, "s": None, "skip": None}
_EOF = object()
_CLOSE = object()


class ConsoleJudge(QueuedJudge):
    """Prompts on ``output_stream`` and reads answers from ``input_stream`` (stdout/stdin by default)."""

    source = "console"

    def __init__(
        self,
        timeout_s: float = 30.0,
        max_pending: int = 16,
        on_full: str = "drop_oldest",
        input_stream: TextIO | None = None,
        output_stream: TextIO | None = None,
        decision_log: str | Path | None = None,
    ) -> None:
        if not timeout_s > 0:
            raise ValueError(f"ConsoleJudge: timeout_s must be > 0, got {timeout_s!r}")
        self.timeout_s = float(timeout_s)
        self._in = input_stream if input_stream is not None else sys.stdin
        self._out = output_stream if output_stream is not None else sys.stdout
        self._lines: queue.Queue = queue.Queue()
        self._stale = False
        super().__init__(max_pending=max_pending, on_full=on_full, decision_log=decision_log)
        self._reader = threading.Thread(target=self._read_lines, name="ConsoleJudge-reader", daemon=True)
        self._reader.start()  # after validation, so a rejected config never consumes stdin

    def _read_lines(self) -> None:
        try:
            for line in iter(self._in.readline, ""):
                self._lines.put(line.strip().lower())
        except (OSError, ValueError):  # a closed or unreadable stream is the end of input
            pass
        self._lines.put(_EOF)

    def _interrupt(self) -> None:
        self._lines.put(_CLOSE)

    def _say(self, text: str, end: str = "\n") -> None:
        self._out.write(text + end)
        self._out.flush()

    def summary(self, offer: Offer) -> str:
        """What the person sees about one offer."""
        traj = offer.trajectory
        diff = traj.eval_return - offer.demo_return
        lines = [
            f"[trainer] episode {offer.episode}, {offer.agent} ({offer.group}), {traj.length} steps, "
            f"ended: {offer.end_reason}",
            f"          evaluation return {traj.eval_return:.2f} vs demonstrations {offer.demo_return:.2f} "
            f"({diff:+.2f})",
        ]
        if offer.plot_path:
            lines.append(f"          plot: {offer.plot_path}")
        return "\n".join(lines)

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
        self._say(self.summary(offer))
        prompt = f"accept {offer.agent} of episode {offer.episode}? [y/n/s] ({self.timeout_s:g} s): "
        self._say(prompt, end="")
        deadline = time.monotonic() + self.timeout_s
        while True:
            remaining = deadline - time.monotonic()
            try:
                if remaining <= 0:
                    raise queue.Empty
                line = self._lines.get(timeout=remaining)
            except queue.Empty:
                self._stale = True
                self._say("\n[trainer] no answer: skipped")
                return Decision.for_offer(offer, None, "timeout")
            if line is _EOF:
                self._lines.put(_EOF)  # every later prompt sees the end of input too
                return Decision.for_offer(offer, None, "eof")
            if line is _CLOSE:
                return Decision.for_offer(offer, None, "closed")
            if line in ANSWERS:
                return Decision.for_offer(offer, ANSWERS[line], self.source)
            self._say(f"please answer y, n or s: {prompt}", end="")
