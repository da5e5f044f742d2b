"""A simulated trainer standing in for the person who judges trajectories.

The rational trainer accepts a trajectory when the episode succeeded (the leader reached the goal) and the
agent's evaluation return beats the mean return of the current demonstrations. The noise models are those
of the B-Pref benchmark (Lee et al., 2021, "B-Pref: Benchmarking Preference-Based Reinforcement
Learning"), adapted from comparing two segments to comparing one trajectory with the demonstrations:

* stochastic (``beta``): accept with the Bradley-Terry probability
  ``exp(beta R) / (exp(beta R) + exp(beta R_demo))``;
* myopic (``gamma < 1``): step t of a T-step trajectory weighs ``gamma ** (T - 1 - t)``, so early steps
  count less; the demonstrations' myopic return is the mean over their per-step reward arrays;
* mistake (``epsilon``): the answer is flipped with probability epsilon;
* skip (``skip_threshold``): no answer when both returns are below the threshold.

Unsuccessful episodes are always rejected, whatever the noise (a person sees the crash). This judge is the
only part of MAGAISIL that reads evaluation rewards.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from magaisil.judges.base import Decision, Judge, Offer


def myopic_return(rewards: np.ndarray, gamma: float) -> float:
    """``sum_t gamma ** (T - 1 - t) * r_t``: the last step weighs 1, earlier steps less (B-Pref myopic)."""
    rewards = np.asarray(rewards, dtype=np.float64)
    if gamma == 1.0:
        return float(rewards.sum())
    weights = gamma ** np.arange(rewards.shape[0] - 1, -1, -1, dtype=np.float64)
    return float(np.dot(weights, rewards))


def bradley_terry(beta: float, value: float, reference: float) -> float:
    """``exp(beta v) / (exp(beta v) + exp(beta ref))`` as a logistic of the difference, without overflow."""
    z = beta * (value - reference)
    if z >= 0:
        return 1.0 / (1.0 + math.exp(-z))
    e = math.exp(z)
    return e / (1.0 + e)


class SimulatedJudge(Judge):
    """Immediate, seeded decisions from evaluation returns, with optional B-Pref noise."""

    source = "simulated"
    wants_plots: ClassVar[bool] = False  # it reads the returns, not the picture
    # Its answers follow from its checkpointed generator: after a resume it re-decides the regenerated
    # offers exactly as before. Replaying them from the log instead would leave the generator behind an
    # uninterrupted run's, and every later noisy (beta, epsilon) decision would differ.
    replays_log_on_resume: ClassVar[bool] = False
    # Its answer to an audited offer costs nobody's time (magaisil.judges.learned): drawn at once from the
    # same checkpointed generator, so a resumed run draws the same.
    audits_free: ClassVar[bool] = True

    def __init__(
        self,
        beta: float | None = None,
        gamma: float = 1.0,
        epsilon: float = 0.0,
        skip_threshold: float | None = None,
        seed: int = 0,
        decision_log: str | Path | None = None,
    ) -> None:
        if beta is not None and not (math.isfinite(beta) and beta >= 0):
            raise ValueError(f"SimulatedJudge: beta must be null or a finite float >= 0, got {beta!r}")
        if not 0.0 < gamma <= 1.0:
            raise ValueError(f"SimulatedJudge: gamma must lie in (0, 1], got {gamma!r}")
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"SimulatedJudge: epsilon must lie in [0, 1], got {epsilon!r}")
        if skip_threshold is not None and not math.isfinite(skip_threshold):
            raise ValueError(f"SimulatedJudge: skip_threshold must be null or finite, got {skip_threshold!r}")
        super().__init__(decision_log=decision_log)
        self.beta = None if beta is None else float(beta)
        self.gamma = float(gamma)
        self.epsilon = float(epsilon)
        self.skip_threshold = None if skip_threshold is None else float(skip_threshold)
        self._rng = np.random.default_rng(seed)

    def returns(self, offer: Offer) -> tuple[float, float]:
        """(agent return, demonstrations' return) as this trainer perceives them (myopic when gamma < 1)."""
        agent = myopic_return(offer.trajectory.eval_rewards, self.gamma)
        if self.gamma == 1.0:
            return agent, float(offer.demo_return)
        if not offer.demo_eval_rewards:
            raise ValueError(f"offer {offer.offer_id}: demo_eval_rewards is empty, needed when gamma < 1")
        demo = float(np.mean([myopic_return(r, self.gamma) for r in offer.demo_eval_rewards]))
        return agent, demo

    def decide(self, offer: Offer) -> Decision:
        """The answer to one offer (draws from the judge's generator when a noise model needs it)."""
        if not offer.success:
            return Decision.for_offer(offer, False, self.source)
        value, reference = self.returns(offer)
        if (
            self.skip_threshold is not None
            and value < self.skip_threshold
            and reference < self.skip_threshold
        ):
            return Decision.for_offer(offer, None, self.source)
        if self.beta is None:
            accepted = value > reference
        else:
            accepted = bool(self._rng.random() < bradley_terry(self.beta, value, reference))
        if self.epsilon > 0 and self._rng.random() < self.epsilon:
            accepted = not accepted
        return Decision.for_offer(offer, accepted, self.source)

    def answer_now(self, offer: Offer) -> Decision:
        return self.decide(offer)

    def offer(self, offers: list[Offer]) -> None:
        decisions = [self.decide(o) for o in offers]
        with self._lock:
            self._ready.extend(decisions)

    def state_dict(self) -> dict[str, Any]:
        return {"rng": self._rng.bit_generator.state}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._rng.bit_generator.state = state["rng"]
