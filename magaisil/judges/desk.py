"""The offer desk: between the training loop and a judge, it keeps the books of what was offered.

It turns finished episodes into offers (one per agent, numbered in order), remembers which are pending,
counts the decided and accepted ones, and hands each accepted trajectory to a receiver (the algorithm's
:meth:`~magaisil.algorithms.base.Algorithm.accept`). After a resume it keeps the judge's logged decisions on
the checkpoint's pending offers and on the offers the resumed run regenerates (same episodes, same offer
ids) and settles them at the polls, in the order they were made, and offers the rest anew; a judge that
re-decides instead (:attr:`Judge.replays_log_on_resume` false) gets the log cut back to the checkpoint.
No decided offer is offered twice.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from magaisil.data.demos import DemoStore
from magaisil.data.episode import Episode
from magaisil.judges.base import Decision, Judge, Offer, make_offers

# receive(offer, agent_index) -> metrics: takes one accepted trajectory (agent_index: its agent's position
# in the episode, which the pool's trajectory ids are built from).
Receiver = Callable[[Offer, int], dict[str, float]]


class OfferDesk:
    """Offers episodes to ``judge`` and hands back what it accepts; all of it checkpointed."""

    def __init__(self, judge: Judge, store: DemoStore, plot: Callable[[Episode], Path] | None = None) -> None:
        self.judge, self.store = judge, store
        self.plot = plot if judge.wants_plots else None
        self.pending: dict[int, tuple[Offer, int]] = {}  # offer id -> (offer, agent index)
        self.logged: dict[int, Decision] = {}  # from the log after a resume, not settled yet (log order)
        self.next_offer_id = 0
        self.accepted = self.decided = 0

    def exchange(self, episodes: list[Episode], receive: Receiver) -> dict[str, float]:
        """Offer ``episodes``, then take the judge's decisions so far; each accepted trajectory goes to
        ``receive`` at once, so a swap it causes shows in the demonstration return of the next offers.

        After a resume, decisions from the log are settled here too, where the uninterrupted run settled
        them (at this poll, not when the offer is made nor when the checkpoint is loaded), in the order
        they were made, before the judge's new ones."""
        metrics: dict[str, float] = {}
        for ep in episodes:
            plot = self.plot(ep) if self.plot else None
            offers = make_offers(ep, self.store, self.next_offer_id, None if plot is None else str(plot))
            self.next_offer_id += len(offers)
            index = {name: i for i, name in enumerate(ep.agents)}
            for o in offers:
                self.pending[o.offer_id] = (o, index[o.agent])
            fresh = [
                o for o in offers if o.offer_id not in self.logged
            ]  # answered before the crash: not asked
            if fresh:
                self.judge.offer(fresh)
        for offer_id in [i for i in self.logged if i in self.pending]:  # log order
            metrics |= self._settle(self.logged.pop(offer_id), receive)
        for decision in self.judge.poll():
            if decision.offer_id in self.pending:
                metrics |= self._settle(decision, receive)
        return metrics

    def _settle(self, decision: Decision, receive: Receiver) -> dict[str, float]:
        offer, agent_index = self.pending.pop(decision.offer_id)
        if decision.accepted is None:
            return {}
        self.decided += 1
        if not decision.accepted:
            return {}
        self.accepted += 1
        return receive(offer, agent_index)

    def metrics(self) -> dict[str, float]:
        return {
            "judge/accepted": float(self.accepted),
            "judge/acceptance_rate": self.accepted / self.decided if self.decided else 0.0,
            "judge/pending": float(len(self.pending)),
        }

    def resume(self) -> None:
        """Right after :meth:`load_state_dict`: reconcile the checkpoint with the judge's decision log.

        Logged decisions on the checkpoint's pending offers and on offers the resumed run will make again
        are kept to be settled at the next polls (:meth:`exchange`); pending offers the log has no decision
        for are offered again at once."""
        log = self.judge.decision_log
        if log is None:
            return
        if not self.judge.replays_log_on_resume:
            log.truncate(keep_below_offer_id=self.next_offer_id)
            return
        self.logged = {
            d.offer_id: d
            for d in log.read()
            if d.offer_id >= self.next_offer_id or d.offer_id in self.pending
        }
        waiting = [offer for offer_id, (offer, _) in self.pending.items() if offer_id not in self.logged]
        if waiting:  # show them again right away, not after a batch
            self.judge.offer(waiting)

    def state_dict(self) -> dict[str, Any]:
        return {
            "judge": self.judge.state_dict(),
            "pending": dict(self.pending),
            "next_offer_id": self.next_offer_id,
            "accepted": self.accepted,
            "decided": self.decided,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.judge.load_state_dict(state["judge"])
        self.pending = dict(state["pending"])
        self.next_offer_id, self.accepted, self.decided = (
            state["next_offer_id"],
            state["accepted"],
            state["decided"],
        )
