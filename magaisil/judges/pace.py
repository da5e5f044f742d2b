"""Pacing of a judging session, in one place for the console and the review page: the counts a person
needs to see to keep up (answered, pending, dropped, timed out: the progress bar, the console, the page),
and what a full queue does (:func:`when_full`).

A full queue either waits (training stops until the person makes room) or drops the oldest waiting offer.
``on_full="pace"`` (the default) waits while the person is answering and drops once they have stepped
away: training waits while their latest answer (before the first, the first question on screen) is less
than ``away_s`` old. So a person answering a question every few seconds loses no offer to a full queue,
however fast training runs, and a run is never stalled for longer than ``away_s`` by somebody who left.
``"wait"`` always waits (every question is asked: the paper's trainer judging every episode);
``"drop_oldest"`` never does.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from magaisil.judges.base import Decision

# Sources of an answer somebody gave (a skip is an answer: the person looked and passed).
ANSWERED = ("simulated", "console", "browser")
# What a full queue does (trainer.on_full); the first is the people-facing judges' default.
ON_FULL = ("pace", "drop_oldest", "wait")


class Presence:
    """Whether the person judging is at it: their latest answer, or before the first answer the first
    question shown, is less than ``away_s`` old on ``clock`` (a skip is an answer; a timeout is not)."""

    def __init__(self, away_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        number = isinstance(away_s, (int, float)) and not isinstance(away_s, bool)
        if not (number and math.isfinite(away_s) and away_s > 0):
            raise ValueError(f"trainer.away_s must be a finite number of seconds > 0, got {away_s!r}")
        self.away_s, self.clock = float(away_s), clock
        self.since: float | None = None  # the latest answer, or the first question shown

    def shown(self) -> None:
        """A question came on screen: before any answer, the person's time starts with the first."""
        if self.since is None:
            self.since = self.clock()

    def answered(self) -> None:
        self.since = self.clock()

    def present(self) -> bool:
        return self.since is None or self.clock() - self.since < self.away_s


def when_full(on_full: str, presence: Presence) -> str:
    """What a full queue does now: ``"wait"`` (training waits for room) or ``"drop"`` (the oldest waiting
    offer goes, unseen). Asked again while training waits, so a person who leaves mid-wait ends it."""
    if on_full == "pace":
        return "wait" if presence.present() else "drop"
    return "drop" if on_full == "drop_oldest" else "wait"


def check_on_full(owner: str, on_full: str) -> None:
    """One line naming the field and the allowed values."""
    if on_full not in ON_FULL:
        raise ValueError(f"{owner}: on_full must be one of {list(ON_FULL)}, got {on_full!r}")


class Pace:
    """Running counts of a judging session, by what happened to each offer: what a person pacing
    themselves needs to see (answered, pending, dropped, timed out), kept in one place for the progress
    bar, the console and the review page."""

    def __init__(self) -> None:
        self.by_source: Counter[str] = Counter()

    def add(self, decisions: list[Decision]) -> None:
        self.by_source.update(d.source for d in decisions)

    def counts(self, pending: int) -> dict[str, int]:
        return {
            "answered": sum(self.by_source[s] for s in ANSWERED),
            "pending": int(pending),
            "dropped": self.by_source["dropped"],
            "timeout": self.by_source["timeout"],
        }

    def text(self, pending: int) -> str:
        c = self.counts(pending)
        return (
            f"{c['answered']} answered, {c['pending']} pending, {c['dropped']} dropped, "
            f"{c['timeout']} timed out"
        )
