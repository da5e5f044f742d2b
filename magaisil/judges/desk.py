"""The offer desk: between the training loop and a judge, it keeps the books of what was offered.

It turns finished episodes into offers (one per agent, numbered in order), remembers which are pending,
counts the decided and accepted ones, and hands each accepted trajectory to a receiver (the algorithm's
:meth:`~magaisil.algorithms.base.Algorithm.accept`). After a resume it keeps the judge's logged decisions on
the checkpoint's pending offers and on the offers the resumed run regenerates (same episodes, same offer
ids) and settles them at the polls, in the order they were made, and offers the rest anew; a judge that
re-decides instead (:attr:`Judge.replays_log_on_resume` false) gets the log cut back to the checkpoint.
No decided offer is offered twice.

What is asked at all is the desk's :class:`~magaisil.judges.asking.AskPolicy`: failed episodes are rejected
unseen, and a query budget's selector picks from a shortlist (:mod:`magaisil.judges.asking`). Those
decisions of the desk's own are logged like the judge's, so the log holds one line per trajectory.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from magaisil.data.demos import DemoStore
from magaisil.data.episode import Episode
from magaisil.judges.asking import AskPolicy, Score, allowance, choose
from magaisil.judges.base import Decision, Judge, Offer, make_offers
from magaisil.judges.pace import Pace

# receive(offer, agent_index) -> metrics: takes one accepted trajectory (agent_index: its agent's position
# in the episode, which the pool's trajectory ids are built from).
Receiver = Callable[[Offer, int], dict[str, float]]


class OfferDesk:
    """Offers episodes to ``judge`` and hands back what it accepts; all of it checkpointed.

    ``policy`` says what is asked (default: every successful episode's agents); ``run_episodes`` spreads a
    per-run budget; ``score`` is the discriminator selector's signal, injected by the training loop;
    ``seed`` seeds the random selector's generator."""

    def __init__(
        self,
        judge: Judge,
        store: DemoStore,
        plot: Callable[[Episode], Path] | None = None,
        policy: AskPolicy | None = None,
        score: Score | None = None,
        run_episodes: int = 1,
        seed: int = 0,
    ) -> None:
        self.judge, self.store = judge, store
        self.plot = plot if judge.wants_plots else None
        self.policy = policy if policy is not None else AskPolicy()
        if self.policy.selector == "discriminator" and score is None:
            raise ValueError("trainer.selector=discriminator needs a score callable (the algorithm's)")
        self.score, self.run_episodes = score, run_episodes
        self.rng = np.random.default_rng(seed)
        self.pending: dict[int, tuple[Offer, int]] = {}  # offer id -> (offer, agent index)
        self.shortlist: list[tuple[Offer, int, Episode]] = []  # candidates waiting for the budget
        self.logged: dict[int, Decision] = {}  # from the log after a resume, not settled yet (log order)
        self.next_offer_id = 0
        self.accepted = self.decided = self.asked = self.episodes_seen = 0
        self.pace = Pace()
        self.told_all_failing = False  # the one line saying why a person has been asked nothing yet

    def exchange(self, episodes: list[Episode], receive: Receiver) -> dict[str, float]:
        """Offer ``episodes`` (as the policy allows), then take the judge's decisions so far; each
        accepted trajectory goes to ``receive`` at once, so a swap it causes shows in the demonstration
        return of the next offers.

        After a resume, decisions from the log are settled here too, where the uninterrupted run settled
        them (at this poll, not when the offer is made nor when the checkpoint is loaded), in the order
        they were made, before the judge's new ones."""
        metrics: dict[str, float] = {}
        own: list[Decision] = []  # decided here, without asking
        ask: list[tuple[Offer, int, Episode]] = []
        for ep in episodes:
            self.episodes_seen += 1
            offers = make_offers(ep, self.store, self.next_offer_id)
            self.next_offer_id += len(offers)
            for index, o in enumerate(offers):  # make_offers keeps the episode's agent order
                if not (ep.success or self.policy.offer_failed):
                    own.append(Decision.for_offer(o, False, "unseen"))
                elif self.policy.unlimited:
                    ask.append((o, index, ep))
                else:
                    self.shortlist.append((o, index, ep))
        if not self.policy.unlimited:
            ask += self._select(own)
        self._ask(ask)
        self._record_own(own)
        self._tell_if_all_failing()
        for offer_id in [i for i in self.logged if i in self.pending]:  # log order
            metrics |= self._settle(self.logged.pop(offer_id), receive)
        for decision in self.judge.poll():
            if decision.offer_id in self.pending:
                metrics |= self._settle(decision, receive)
        return metrics

    def _tell_if_all_failing(self) -> None:
        """A person waiting for questions is told once, in one line, when every episode so far failed and
        was therefore rejected unseen: a short run can end without a single question. Said once per
        process: the first offer asked ends that silence, and the bar and the page count the rest."""
        unseen = self.pace.by_source["unseen"]
        if self.told_all_failing or self.asked or not unseen or unseen < self.next_offer_id:
            return
        self.told_all_failing = True
        n = self.episodes_seen
        failed = "the first episode failed" if n == 1 else f"the first {n} episodes all failed"
        self.judge.notice(
            f"[trainer] {failed}; a failed episode is rejected without being shown, so nothing has been "
            f"asked yet (trainer.offer_failed=true shows them too)"
        )

    def _select(self, own: list[Decision]) -> list[tuple[Offer, int, Episode]]:
        """The shortlist's chosen offers once the budget allows one; the rest go to ``own`` as not asked."""
        k = allowance(self.policy, self.run_episodes, self.episodes_seen, self.asked)
        if not k or not self.shortlist:
            return []
        trajectories = [o.trajectory for o, _, _ in self.shortlist]
        chosen = set(choose(trajectories, k, self.policy.selector, self.rng, self.score))
        picked = [item for i, item in enumerate(self.shortlist) if i in chosen]
        own += [
            Decision.for_offer(o, None, "not_asked")
            for i, (o, _, _) in enumerate(self.shortlist)
            if i not in chosen
        ]
        self.shortlist = []
        return picked

    def _ask(self, items: list[tuple[Offer, int, Episode]]) -> None:
        """Hand ``items`` to the judge, one call per episode, each with the demonstrations as they are now
        and its episode's plot (drawn once, and only for episodes that are asked about)."""
        by_episode: dict[int, list[tuple[Offer, int, Episode]]] = {}
        for item in items:
            by_episode.setdefault(item[0].episode, []).append(item)
        for group in by_episode.values():
            plot = self.plot(group[0][2]) if self.plot else None
            offers = []
            for o, index, _ in group:
                o = dataclasses.replace(
                    o,
                    demo_return=self.store.mean_episode_return(o.group),
                    demo_eval_rewards=self.store.episode_reward_arrays(o.group),
                    plot_path=None if plot is None else str(plot),
                )
                self.pending[o.offer_id] = (o, index)
                offers.append(o)
            self.asked += len(offers)
            fresh = [
                o for o in offers if o.offer_id not in self.logged
            ]  # answered before the crash: not asked
            if fresh:
                self.judge.offer(fresh)

    def _record_own(self, decisions: list[Decision]) -> None:
        """Count and log the desk's own decisions (a resumed run finds those it made before in the log)."""
        new = [d for d in decisions if self.logged.pop(d.offer_id, None) is None]
        if new and self.judge.decision_log is not None:
            self.judge.decision_log.append(new)
        self.pace.add(decisions)
        self.decided += sum(d.accepted is not None for d in decisions)

    def _settle(self, decision: Decision, receive: Receiver) -> dict[str, float]:
        offer, agent_index = self.pending.pop(decision.offer_id)
        self.pace.add([decision])
        if decision.accepted is None:
            return {}
        self.decided += 1
        if not decision.accepted:
            return {}
        self.accepted += 1
        return receive(offer, agent_index)

    def counts(self) -> dict[str, int]:
        """What the trainer has been asked and answered so far (progress bar, review page, MLflow)."""
        return self.pace.counts(len(self.pending)) | {
            "asked": self.asked,
            "rejected_unseen": self.pace.by_source["unseen"],
            "not_asked": self.pace.by_source["not_asked"],
        }

    def metrics(self) -> dict[str, float]:
        return {
            "judge/accepted": float(self.accepted),
            "judge/acceptance_rate": self.accepted / self.decided if self.decided else 0.0,
        } | {f"judge/{k}": float(v) for k, v in self.counts().items()}

    def postfix(self) -> dict[str, str]:
        """The pacing counts for the progress bar: answered, pending, dropped, timed out."""
        c = self.counts()
        return {
            "ans": str(c["answered"]),
            "pend": str(c["pending"]),
            "drop": str(c["dropped"]),
            "tout": str(c["timeout"]),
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
            "shortlist": list(self.shortlist),
            "next_offer_id": self.next_offer_id,
            "accepted": self.accepted,
            "decided": self.decided,
            "asked": self.asked,
            "episodes_seen": self.episodes_seen,
            "by_source": dict(self.pace.by_source),
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.judge.load_state_dict(state["judge"])
        self.pending = dict(state["pending"])
        self.next_offer_id, self.accepted, self.decided = (
            state["next_offer_id"],
            state["accepted"],
            state["decided"],
        )
        # Checkpoints from before the query budget: nothing shortlisted, every offer asked.
        self.shortlist = list(state.get("shortlist", []))
        self.asked = state.get("asked", self.next_offer_id)
        self.episodes_seen = state.get("episodes_seen", 0)
        self.pace.by_source.clear()
        self.pace.by_source.update(state.get("by_source", {}))
        if "rng" in state:
            self.rng.bit_generator.state = state["rng"]
