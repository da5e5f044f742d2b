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

With a learned judge (``trainer.learned``, :mod:`magaisil.judges.learned`) the desk also decides the offers
that judge is sure about (source ``"learned"``, with its probability), sends the budget's questions to the
ones it is least sure about, teaches it every answer the trainer gives, and audits a share of its decisions:
with a person the audited offer is asked (and the person's answer applied), with the simulated trainer its
answer is drawn at once and compared, outside the budget.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.judges.asking import AskPolicy, Score, allowance, choose
from magaisil.judges.base import Decision, Judge, Offer, make_offers
from magaisil.judges.learned import LearnedJudge
from magaisil.judges.pace import ANSWERED, Pace

if TYPE_CHECKING:  # the store's type only: the judges load without torch or tensordict
    from magaisil.data.demos import DemoStore

log = logging.getLogger(__name__)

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
        learned = self.policy.learned
        self.learned = LearnedJudge(learned, seed) if learned is not None else None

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
        learned_accepts: list[tuple[Offer, int]] = []  # the learned judge's accepts, received below
        for ep in episodes:
            self.episodes_seen += 1
            offers = make_offers(ep, self.store, self.next_offer_id)
            self.next_offer_id += len(offers)
            for index, o in enumerate(offers):  # make_offers keeps the episode's agent order
                if not (ep.success or self.policy.offer_failed):
                    own.append(Decision.for_offer(o, False, "unseen"))
                elif self._learned_decides(o, index, ep, own, ask, learned_accepts):
                    pass
                elif self.policy.unlimited:
                    ask.append((o, index, ep))
                else:
                    self.shortlist.append((o, index, ep))
        if not self.policy.unlimited:
            ask += self._select(own, already=len(ask))
        self._ask(ask)
        self._record_own(own)
        self._tell_if_all_failing()
        for offer, index in learned_accepts:  # counted as decided by _record_own
            self.accepted += 1
            metrics |= receive(offer, index)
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

    def _learned_decides(
        self,
        offer: Offer,
        index: int,
        ep: Episode,
        own: list[Decision],
        ask: list[tuple[Offer, int, Episode]],
        accepts: list[tuple[Offer, int]],
    ) -> bool:
        """Whether the learned judge takes ``offer`` off the trainer's hands: it decides it (into ``own``,
        its accepts into ``accepts``) or, audited with a person, asks it (into ``ask``, marked)."""
        lj = self.learned
        if lj is None:
            return False
        prior = self.logged.get(offer.offer_id)  # a resumed person's run: the log before the crash wins
        if prior is not None:
            if prior.source != "learned":
                return False  # the trainer's answer, settled from the log; never re-decided
            own.append(Decision.for_offer(offer, prior.accepted, "learned", probability=prior.probability))
            lj.count_decision(bool(prior.accepted))
            if prior.accepted:
                accepts.append((offer, index))
            return True
        if not lj.decides(offer.group):
            return False
        view = lj.assess(offer.trajectory)
        if view.verdict is None:
            return False
        if lj.draw_audit():
            if self.judge.audits_free:  # compared at once, outside the budget; its decision stands
                answer = self.judge.answer_now(offer).accepted
                if answer is not None:
                    self._audited(view.probability, answer)
            elif self._may_ask(len(ask)):  # a person's audit is a question: asked, answer applied
                ask.append((dataclasses.replace(offer, audit=view.probability), index, ep))
                return True
        own.append(Decision.for_offer(offer, view.verdict, "learned", probability=view.probability))
        lj.count_decision(view.verdict)
        if view.verdict:
            accepts.append((offer, index))
        return True

    def _may_ask(self, queued: int) -> bool:
        """Whether the budget allows one more question now, ``queued`` already waiting to be asked."""
        k = allowance(self.policy, self.run_episodes, self.episodes_seen, self.asked + queued)
        return k is None or k > 0

    def _audited(self, probability: float, answer: bool) -> None:
        """Count an audit; the one line that the learned judge stops, said to the person and the log."""
        assert self.learned is not None
        line = self.learned.record_audit(probability, answer)
        if line is not None:
            log.warning(line)
            self.judge.notice(line)

    def _select(self, own: list[Decision], already: int = 0) -> list[tuple[Offer, int, Episode]]:
        """The shortlist's chosen offers once the budget allows one (``already`` of it taken by audits);
        the rest go to ``own`` as not asked."""
        k = allowance(self.policy, self.run_episodes, self.episodes_seen, self.asked + already)
        if not k or not self.shortlist:
            return []
        trajectories = [o.trajectory for o, _, _ in self.shortlist]
        chosen = set(self._choose(trajectories, k))
        picked = [item for i, item in enumerate(self.shortlist) if i in chosen]
        own += [
            Decision.for_offer(o, None, "not_asked")
            for i, (o, _, _) in enumerate(self.shortlist)
            if i not in chosen
        ]
        self.shortlist = []
        return picked

    def _choose(self, trajectories: list[AgentTrajectory], k: int) -> list[int]:
        """The configured selector's picks, or, once the learned judge's models of every group on the
        shortlist are ready, the ``k`` offers its ensemble disagrees on most (PEBBLE)."""
        lj = self.learned
        if lj is None or k >= len(trajectories) or not lj.steers({t.group for t in trajectories}):
            return choose(trajectories, k, self.policy.selector, self.rng, self.score)
        spread = np.array([lj.assess(t).disagreement for t in trajectories])
        return sorted(int(i) for i in np.argsort(-spread, kind="stable")[:k])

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
        if self.learned is not None:
            self.judge.observe([d for d in new if d.source == "learned"])

    def _settle(self, decision: Decision, receive: Receiver) -> dict[str, float]:
        offer, agent_index = self.pending.pop(decision.offer_id)
        self.pace.add([decision])
        if decision.accepted is None:
            return {}
        if self.learned is not None and decision.source in ANSWERED:  # a trainer's answer: a label
            if offer.audit is not None:
                self._audited(offer.audit, decision.accepted)
            self.learned.learn(offer.trajectory, decision.accepted)
        self.decided += 1
        if not decision.accepted:
            return {}
        self.accepted += 1
        return receive(offer, agent_index)

    def counts(self) -> dict[str, int]:
        """What the trainer has been asked and answered so far (progress bar, review page, MLflow)."""
        counts = self.pace.counts(len(self.pending)) | {
            "asked": self.asked,
            "rejected_unseen": self.pace.by_source["unseen"],
            "not_asked": self.pace.by_source["not_asked"],
        }
        return counts | (self.learned.counts() if self.learned is not None else {})

    def metrics(self) -> dict[str, float]:
        out = {
            "judge/accepted": float(self.accepted),
            "judge/acceptance_rate": self.accepted / self.decided if self.decided else 0.0,
        } | {f"judge/{k}": float(v) for k, v in self.counts().items()}
        return out | (self.learned.metrics() if self.learned is not None else {})

    def postfix(self) -> dict[str, str]:
        """The pacing counts for the progress bar: answered, pending, dropped, timed out (and the learned
        judge's decisions and agreement)."""
        c = self.counts()
        out = {
            "ans": str(c["answered"]),
            "pend": str(c["pending"]),
            "drop": str(c["dropped"]),
            "tout": str(c["timeout"]),
        }
        return out | (self.learned.postfix() if self.learned is not None else {})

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
            "learned": self.learned.state_dict() if self.learned is not None else None,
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
        if self.learned is not None and state.get("learned") is not None:
            self.learned.load_state_dict(state["learned"])
