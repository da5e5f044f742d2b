"""The review page's queue: which offers wait, which episodes are on screen and since when, what was settled.

Kept apart from :class:`~magaisil.judges.browser.judge.BrowserJudge` so that the queue's rules read in one
place, without the lock, the decision log or the server: an episode is queued and settled whole, never split;
the ``show_at_once`` oldest pending episodes are on screen, never dropped and outside ``max_pending``; an
offer is settled once and its answer remembered. The judge holds its lock around every call, writes the log
before :meth:`ReviewQueue.settle` and decides what a full queue does (``on_full``).
"""

from __future__ import annotations

import time
from typing import Any

from magaisil.judges.base import Decision, Offer


def by_episode(offers: list[Offer]) -> list[tuple[int, list[Offer]]]:
    """``offers`` grouped by episode, episodes and offers in arrival order."""
    groups: dict[int, list[Offer]] = {}
    for o in offers:
        groups.setdefault(o.episode, []).append(o)
    return list(groups.items())


class ReviewQueue:
    """Pending offers in arrival order, the episodes on screen, and every settled offer's decision."""

    def __init__(self, show_at_once: int, max_pending: int, timeout_s: float | None) -> None:
        self.show_at_once, self.max_pending, self.timeout_s = show_at_once, max_pending, timeout_s
        self.pending: dict[int, Offer] = {}  # not yet decided, in arrival order
        self.episodes: dict[int, list[Offer]] = {}  # every offer of each episode with a pending offer
        self.facts: dict[int, dict[str, Any]] = {}  # offer id -> what the page lists about the agent
        self.plots: dict[int, str] = {}  # offer id -> its plot, while its episode is shown or waiting
        self.decided: dict[int, Decision] = {}  # every settled offer: answers repeats without acting
        self.shown: dict[int, tuple[float, float]] = {}  # episode on screen -> (monotonic, wall) shown at
        self.latest_episode = -1  # the newest episode offered: the header never lags the queue

    def sort(self, items: list[Offer]) -> tuple[list[Offer], list[Decision]]:
        """Of one episode's ``items``: the new ones, and the decisions of those settled before (an offer
        already pending is neither)."""
        fresh, repeats = [], []
        for item in items:
            if item.offer_id in self.pending:
                continue
            prior = self.decided.get(item.offer_id)
            if prior is not None:
                repeats.append(prior)
            else:
                fresh.append(item)
        return fresh, repeats

    def add(self, items: list[Offer], facts: list[dict[str, Any]]) -> None:
        """Queue new offers (one episode's, after room was made) with what the page lists about each."""
        for item, fact in zip(items, facts, strict=True):
            self.latest_episode = max(self.latest_episode, item.episode)
            self.pending[item.offer_id] = item
            self.episodes.setdefault(item.episode, []).append(item)
            self.facts[item.offer_id] = fact
            if item.plot_path:
                self.plots[item.offer_id] = item.plot_path
        self.refresh_shown()

    def pending_episodes(self) -> list[int]:
        return list(dict.fromkeys(o.episode for o in self.pending.values()))

    def waiting_episodes(self) -> list[int]:
        """The pending episodes behind the ones on screen, oldest first."""
        return [e for e in self.pending_episodes() if e not in self.shown]

    def waiting_offers(self) -> int:
        return sum(1 for o in self.pending.values() if o.episode not in self.shown)

    def refresh_shown(self) -> None:
        """The ``show_at_once`` oldest pending episodes are on screen; each keeps the time it came on."""
        on = self.pending_episodes()[: self.show_at_once]
        self.shown = {e: self.shown.get(e) or (time.monotonic(), time.time()) for e in on}

    def full_for(self, episode: int, n: int) -> bool:
        """Whether ``n`` more offers of ``episode`` exceed ``max_pending`` behind the full screen."""
        return (
            episode not in self.shown
            and len(self.shown) >= self.show_at_once
            and self.waiting_offers() + n > self.max_pending
        )

    def unanswered(self, source: str, episode: int | None = None) -> list[Decision]:
        """No-answer decisions (not yet settled) on the pending offers, of ``episode`` only if given."""
        return [
            Decision.for_offer(o, None, source)
            for o in self.pending.values()
            if episode is None or o.episode == episode
        ]

    def expired(self) -> list[Decision]:
        """No-answer decisions (not yet settled) on the episodes on screen longer than ``timeout_s``."""
        if self.timeout_s is None:
            return []
        now = time.monotonic()
        return [
            Decision.for_offer(o, None, "timeout", shown_at=self.shown[o.episode][1])
            for o in self.pending.values()
            if o.episode in self.shown and now - self.shown[o.episode][0] >= self.timeout_s
        ]

    def time_left(self, episode: int) -> float | None:
        """Seconds before the episode on screen times out; None without ``timeout_s``."""
        if self.timeout_s is None:
            return None
        return max(0.0, self.timeout_s - (time.monotonic() - self.shown[episode][0]))

    def shown_at(self, episode: int) -> float | None:
        """The wall-clock time ``episode`` came on screen; None if it is not on screen."""
        return self.shown.get(episode, (0.0, None))[1]

    def settle(self, decisions: list[Decision]) -> None:
        """Record ``decisions`` on pending offers; an episode with none left leaves the queue."""
        for d in decisions:
            offer = self.pending.pop(d.offer_id)
            self.decided[d.offer_id] = d
            if not any(o.episode == offer.episode for o in self.pending.values()):
                for o in self.episodes.pop(offer.episode, ()):
                    self.facts.pop(o.offer_id, None)
                    self.plots.pop(o.offer_id, None)
        self.refresh_shown()
