"""Which trajectories a trainer is asked about: failed episodes, the query budget and its selector.

A person cannot answer two offers per episode for a thousand episodes, and most early episodes crash.
So, by default and for every judge, an episode that did not succeed is rejected without being shown
(source ``"unseen"``): that is what the simulated trainer answers anyway (it rejects every unsuccessful
episode without reading its return), so faithful simulated-judge training is unchanged.
``offer_failed=True`` shows them.

A query budget (``budget`` offers per run, or per ``budget_every`` episodes) keeps the questions to what a
person can answer. The allowance accrues evenly over the episodes (``budget * episodes / every``); the
candidates that arrive while none is available wait on a shortlist, and when an offer becomes available the
selector picks from the shortlist and the rest are not asked (source ``"not_asked"``), so every answer is
the best of its window, not simply the next episode. Unused allowance carries over, so a run with enough
successful episodes asks exactly ``budget`` questions. Selectors (none of them reads the evaluation reward):

* ``all``: first come, first asked (with no budget: every offer, the paper's setting);
* ``random``: uniformly at random, from the desk's own seeded generator;
* ``discriminator``: the trajectories the agent group's own discriminator finds most expert-like (mean
  logit of D_g on the trajectory's (o, a) pairs, an injected ``score`` callable). The candidates are
  ranked within their group first, since the leader's and the follower's discriminators have different
  scales. These are the offers most likely to be accepted, and an accepted trajectory is what fills the
  pool, so each answer spent on them is the one most likely to move the demonstrations forward.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from magaisil.data.episode import AgentTrajectory
from magaisil.judges.learned import LearnedConfig

SELECTORS = ("all", "random", "discriminator")
# Keys of the trainer config that belong to the offer desk, not to the judge's constructor.
ASK_KEYS = ("offer_failed", "budget", "budget_every", "selector", "learned")

# score(trajectory) -> how expert-like the agent group's discriminator finds it (higher: more)
Score = Callable[[AgentTrajectory], float]


@dataclass(frozen=True)
class AskPolicy:
    """What the offer desk asks about (``conf/trainer/*.yaml``: offer_failed, budget, budget_every,
    selector, learned). ``learned`` (a mapping, :class:`~magaisil.judges.learned.LearnedConfig`) lets a
    learned judge decide the offers it is sure about and send the budget's questions to the others."""

    offer_failed: bool = False
    budget: int | None = None
    budget_every: int | None = None
    selector: str = "all"
    learned: LearnedConfig | dict[str, Any] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.learned, LearnedConfig):
            object.__setattr__(self, "learned", LearnedConfig.from_config(self.learned))
        if not isinstance(self.offer_failed, bool):
            raise ValueError(f"trainer.offer_failed must be true or false, got {self.offer_failed!r}")
        for name in ("budget", "budget_every"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
                raise ValueError(f"trainer.{name} must be null or an int >= 1, got {value!r}")
        if self.selector not in SELECTORS:
            raise ValueError(f"trainer.selector must be one of {list(SELECTORS)}, got {self.selector!r}")
        if self.budget is None and self.budget_every is not None:
            raise ValueError("trainer.budget_every needs trainer.budget (offers per that many episodes)")
        if self.budget is None and self.selector != "all":
            raise ValueError(
                f"trainer.selector={self.selector} needs trainer.budget (without one every offer is asked)"
            )

    @property
    def unlimited(self) -> bool:
        return self.budget is None


def split_trainer_config(trainer: dict[str, Any]) -> tuple[AskPolicy, dict[str, Any]]:
    """The offer desk's policy and the remaining keys, which are the judge's constructor arguments."""
    policy = AskPolicy(**{k: trainer[k] for k in ASK_KEYS if k in trainer})
    return policy, {k: v for k, v in trainer.items() if k not in ASK_KEYS}


def score_for(policy: AskPolicy, algorithm: Any, slot: Any) -> Score | None:
    """The selector's learned signal from ``algorithm``: its ``expert_likeness`` as one seed's part of it
    (``slot``, the seed's :class:`~magaisil.algorithms.seed.SeedSlot`) sees it, or None if not needed; fails
    in one line when the algorithm has no discriminator to ask."""
    if policy.selector != "discriminator":
        return None
    score = getattr(algorithm, "expert_likeness", None)
    if score is None:
        raise ValueError(
            f"trainer.selector=discriminator needs an algorithm with a discriminator; algo "
            f"{getattr(algorithm, 'name', type(algorithm).__name__)!r} has none (use selector=random or all)"
        )
    return functools.partial(score, slot=slot)


def allowance(policy: AskPolicy, run_episodes: int, episodes_seen: int, asked: int) -> int | None:
    """Offers that may be asked now: the budget earned by ``episodes_seen`` less those already asked
    (None: no budget). Per run (``budget_every`` null) the budget is spread over ``run_episodes``."""
    if policy.budget is None:
        return None
    every = policy.budget_every or run_episodes
    earned = policy.budget * episodes_seen // max(1, every)
    if policy.budget_every is None:
        earned = min(earned, policy.budget)
    return max(0, earned - asked)


def choose(
    trajectories: list[AgentTrajectory],
    k: int,
    selector: str,
    rng: np.random.Generator,
    score: Score | None = None,
) -> list[int]:
    """Indices (ascending) of the ``k`` trajectories to ask about; reads observations and actions only."""
    n = len(trajectories)
    if k >= n:
        return list(range(n))
    if k <= 0:
        return []
    if selector == "all":
        return list(range(k))
    if selector == "random":
        return sorted(int(i) for i in rng.choice(n, size=k, replace=False))
    if score is None:
        raise ValueError("selector 'discriminator' needs a score callable")
    scores = np.array([float(score(t)) for t in trajectories])
    rank = np.empty(n)  # within-group rank fraction: 0 = the group's most expert-like
    for group in {t.group for t in trajectories}:
        idx = np.array([i for i, t in enumerate(trajectories) if t.group == group])
        order = idx[np.argsort(-scores[idx], kind="stable")]
        rank[order] = (np.arange(len(order)) + 0.5) / len(order)
    return sorted(int(i) for i in np.argsort(rank, kind="stable")[:k])
