"""A learned judge: a model of the trainer's answers that decides the offers it is sure about itself.

A person can answer a hundred offers, not a thousand. Per agent group an ensemble of logistic models
(online bagging: each answer enters each member with a Poisson(1) weight, Oza & Russell 2001) learns
accept / reject from the trainer's answers (skips, timeouts, drops are not labels), on the per-episode
summaries of the series the person is shown (:mod:`magaisil.judges.features`; never an evaluation reward).
It decides an offer only when the ensemble's mean probability is past ``threshold`` and every member
agrees; the budget's questions go to the offers its members disagree on most (PEBBLE's disagreement
sampling, Lee et al. 2021). Why this model: ``benchmarks/learned_judge.py`` (cited in
``conf/variant/learned_judge.yaml``).

It is audited: a fraction ``audit_fraction`` of the offers it would decide is put to the trainer instead
(the trainer's answer is the one applied; the person is never overridden), and the agreement is counted.
When its agreement over the latest ``audit_window`` audits (``min_audits`` of them at least) falls below
``min_agreement`` it stops deciding for the rest of the run, and says so: a window, not the whole run,
because the trainer's bar rises as the pool swaps, and a hundred early agreements would hide a late drift.
Everything (answers seen, members' weights, its generator, the audit counts) is in :meth:`state_dict`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from magaisil.checks import unknown_key
from magaisil.data.episode import AgentTrajectory
from magaisil.judges.features import FEATURES, summarize

NEWTON_STEPS = 12  # IRLS iterations per refit, from zero: converged to ~1e-9 on the benchmark's sets
# Where the budget's questions go once the models are ready: to the offers the ensemble disagrees on most
# (PEBBLE), or by the desk's configured selector (the "pseudo-labels only" ablation).
QUERIES = ("uncertainty", "selector")
# The counters a checkpoint keeps, in its order (LearnedJudge.state_dict).
COUNTS = ("decided", "accepted", "audited", "agreed", "audited_accepts", "right_accepts")


@dataclass(frozen=True)
class LearnedConfig:
    """``trainer.learned`` (``conf/variant/learned_judge.yaml``); every check fails in one line."""

    enabled: bool = False
    decide: bool = True  # false: it never decides, only steers the questions (the "queries only" ablation)
    query: str = "uncertainty"  # QUERIES
    ensemble: int = 5  # members of the ensemble
    threshold: float = 0.9  # mean P(accept) >= threshold accepts, <= 1 - threshold rejects
    min_labels: int = 20  # answers of a group (both kinds among them) before it decides that group's offers
    min_each: int = 3  # of which at least this many accepts and this many rejects
    window: int | None = 200  # the latest answers it learns from (the bar rises as the pool swaps)
    l2: float = 1.0  # ridge penalty on the standardised features' weights
    audit_fraction: float = 0.1  # of the offers it would decide, the share put to the trainer instead
    min_audits: int = 10  # audits answered before its agreement can stop it
    audit_window: int = 30  # the latest audits the stopping rule's agreement is over
    min_agreement: float = 0.75  # below this agreement with the trainer it stops deciding

    def __post_init__(self) -> None:
        def fail(name: str, allowed: str) -> None:
            raise ValueError(f"trainer.learned.{name} must be {allowed}, got {getattr(self, name)!r}")

        def count(name: str, low: int) -> bool:
            value = getattr(self, name)
            return isinstance(value, int) and not isinstance(value, bool) and value >= low

        for name in ("enabled", "decide"):
            if not isinstance(getattr(self, name), bool):
                fail(name, "true or false")
        if self.query not in QUERIES:
            fail("query", f"one of {list(QUERIES)}")
        for name, low in (
            ("ensemble", 1),
            ("min_labels", 2),
            ("min_each", 1),
            ("min_audits", 1),
            ("audit_window", 1),
        ):
            if not count(name, low):
                fail(name, f"an int >= {low}")
        if self.window is not None and not count("window", 2):
            fail("window", "null or an int >= 2")
        if self.window is not None and self.window < self.min_labels:
            fail("window", f"null or >= min_labels ({self.min_labels})")
        if not 0.5 < self.threshold < 1.0:
            fail("threshold", "in (0.5, 1)")
        if not (math.isfinite(self.l2) and self.l2 > 0):
            fail("l2", "a finite float > 0")
        if not 0.0 <= self.audit_fraction <= 1.0:
            fail("audit_fraction", "in [0, 1]")
        if not 0.0 <= self.min_agreement <= 1.0:
            fail("min_agreement", "in [0, 1]")

    @classmethod
    def from_config(cls, value: dict[str, Any] | None) -> LearnedConfig | None:
        """The config of an enabled learned judge, or None (``trainer.learned`` null or not enabled)."""
        if value is None:
            return None
        if not isinstance(value, dict):
            raise ValueError(f"trainer.learned must be null or a mapping, got {value!r}")
        names = [f.name for f in fields(cls)]
        for key in value:
            if key not in names:
                raise unknown_key(f"trainer.learned.{key}", names)
        cfg = cls(**value)
        return cfg if cfg.enabled else None


@dataclass(frozen=True)
class Assessment:
    """The learned judge's view of one offer."""

    probability: float  # ensemble mean P(the trainer accepts)
    disagreement: float  # std of the members' probabilities (what the budget's questions go to)
    verdict: bool | None  # its decision when confident, else None


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * z))  # = 1 / (1 + exp(-z)), without overflow


class GroupModel:
    """One agent group's answers and ensemble (``features``: rows of :func:`summarize`)."""

    def __init__(self, cfg: LearnedConfig) -> None:
        self.cfg = cfg
        d = len(FEATURES)
        self.x = np.zeros((0, d))
        self.y = np.zeros(0)
        self.weights = np.zeros((0, cfg.ensemble))  # each answer's Poisson(1) weight in each member
        self.coef = np.zeros((cfg.ensemble, d + 1))
        self.mean, self.scale = np.zeros(d), np.ones(d)

    @property
    def ready(self) -> bool:
        accepts = int(self.y.sum())
        return len(self.y) >= self.cfg.min_labels and min(accepts, len(self.y) - accepts) >= self.cfg.min_each

    def add(self, x: np.ndarray, accepted: bool, rng: np.random.Generator) -> None:
        """Learn one answer: append it (dropping those past ``window``) and refit every member."""
        w = rng.poisson(1.0, size=(1, self.cfg.ensemble)).astype(np.float64)
        self.x = np.vstack([self.x, x[None]])
        self.y = np.append(self.y, float(accepted))
        self.weights = np.vstack([self.weights, w])
        if self.cfg.window is not None and len(self.y) > self.cfg.window:
            self.x, self.y, self.weights = (a[-self.cfg.window :] for a in (self.x, self.y, self.weights))
        self.fit()

    def fit(self) -> None:
        """Ridge logistic regression per member by Newton's method (IRLS) from zero: deterministic."""
        self.mean = self.x.mean(axis=0)
        std = self.x.std(axis=0)
        self.scale = np.where(std > 1e-9, std, 1.0)
        z = np.hstack([np.ones((len(self.y), 1)), (self.x - self.mean) / self.scale])
        ridge = np.full(z.shape[1], self.cfg.l2)
        ridge[0] = 1e-6  # the intercept is (almost) free
        self.coef = np.zeros((self.cfg.ensemble, z.shape[1]))
        for m in range(self.cfg.ensemble):
            w, beta = self.weights[:, m], np.zeros(z.shape[1])
            for _ in range(NEWTON_STEPS):
                p = _sigmoid(z @ beta)
                grad = z.T @ (w * (p - self.y)) + ridge * beta
                hess = (z * (w * p * (1.0 - p))[:, None]).T @ z + np.diag(ridge)
                beta = beta - np.linalg.solve(hess, grad)
            self.coef[m] = beta

    def members(self, x: np.ndarray) -> np.ndarray:
        """Each member's P(accept) of feature rows ``x`` [n, d] -> [n, ensemble]."""
        z = np.hstack([np.ones((len(x), 1)), (x - self.mean) / self.scale])
        return _sigmoid(z @ self.coef.T)

    def state_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k).copy() for k in ("x", "y", "weights", "coef", "mean", "scale")}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for k, v in state.items():
            setattr(self, k, np.array(v, dtype=np.float64))


class LearnedJudge:
    """Per-group models of the trainer's answers, their audit and whether they still decide."""

    def __init__(self, cfg: LearnedConfig, seed: int = 0) -> None:
        self.cfg = cfg
        self.rng = np.random.default_rng([int(seed), 26])  # its own stream, apart from the desk's
        self.models: dict[str, GroupModel] = {}
        self.decided = self.accepted = 0  # offers it decided itself, of which accepted
        self.audited = self.agreed = 0  # audited offers the trainer answered, and agreed on
        self.audited_accepts = self.right_accepts = 0  # of those, the ones it would have accepted
        self.recent: list[bool] = []  # agreement of the latest audit_window audits
        self.suspended = False

    def model(self, group: str) -> GroupModel:
        return self.models.setdefault(group, GroupModel(self.cfg))

    def ready(self, group: str) -> bool:
        """Whether its model of ``group`` is trusted now: enough answers of both kinds, not stopped."""
        return not self.suspended and self.model(group).ready

    def decides(self, group: str) -> bool:
        """Whether it decides ``group``'s offers now (ready, and deciding is on)."""
        return self.cfg.decide and self.ready(group)

    def steers(self, groups: set[str]) -> bool:
        """Whether the budget's questions among offers of ``groups`` go to its least certain ones."""
        return self.cfg.query == "uncertainty" and all(self.ready(g) for g in groups)

    def assess(self, trajectory: AgentTrajectory) -> Assessment:
        """Its probability, disagreement and (when confident) verdict; reads :func:`summarize` only."""
        p = self.model(trajectory.group).members(summarize(trajectory)[None])[0]
        mean, t = float(p.mean()), self.cfg.threshold
        verdict = True if mean >= t and p.min() >= 0.5 else False if mean <= 1 - t and p.max() < 0.5 else None
        return Assessment(mean, float(p.std()), verdict)

    def learn(self, trajectory: AgentTrajectory, accepted: bool) -> None:
        """One answer of the trainer (a person's or the simulated trainer's, never its own)."""
        self.model(trajectory.group).add(summarize(trajectory), accepted, self.rng)

    def draw_audit(self) -> bool:
        """Whether the next offer it is sure about goes to the trainer instead (one draw per such offer)."""
        return bool(self.rng.random() < self.cfg.audit_fraction)

    def count_decision(self, accepted: bool) -> None:
        self.decided += 1
        self.accepted += int(accepted)

    def record_audit(self, probability: float, answer: bool) -> str | None:
        """Compare its guess on an audited offer with the trainer's answer; the one line saying it stops
        deciding when its agreement falls below ``min_agreement``, else None."""
        guess = probability >= 0.5
        self.audited += 1
        self.agreed += int(guess == answer)
        self.recent = (self.recent + [guess == answer])[-self.cfg.audit_window :]
        if guess:
            self.audited_accepts += 1
            self.right_accepts += int(answer)
        recent = sum(self.recent) / len(self.recent)
        if self.suspended or len(self.recent) < self.cfg.min_audits or recent >= self.cfg.min_agreement:
            return None
        self.suspended = True
        return (
            f"[trainer] the learned judge agreed with the trainer on {sum(self.recent)} of the latest "
            f"{len(self.recent)} audited offers ({recent:.1%} < trainer.learned.min_agreement "
            f"{self.cfg.min_agreement:.1%}): "
            f"it stops deciding, and every offer the budget allows is asked again"
        )

    @property
    def agreement(self) -> float:
        return self.agreed / self.audited if self.audited else float("nan")

    @property
    def precision(self) -> float:
        return self.right_accepts / self.audited_accepts if self.audited_accepts else float("nan")

    def counts(self) -> dict[str, int]:
        """Its decisions and audits, beside the desk's counts (progress status, review page)."""
        return {
            "learned_decisions": self.decided,
            "learned_audited": self.audited,
            "learned_agreed": self.agreed,
        }

    def metrics(self) -> dict[str, float]:
        """``judge/learned_*`` for MLflow; agreement and precision only once they are defined (an audit,
        an audited accept), so no NaN reaches the tracker."""
        out = {
            "judge/learned_decisions": float(self.decided),
            "judge/learned_accepted": float(self.accepted),
            "judge/learned_audited": float(self.audited),
            "judge/learned_labels": float(sum(len(m.y) for m in self.models.values())),
            "judge/learned_deciding": float(not self.suspended),
        }
        if self.audited:
            out["judge/learned_agreement"] = self.agreement
        if self.audited_accepts:
            out["judge/learned_precision"] = self.precision
        return out

    def postfix(self) -> dict[str, str]:
        """Its decisions and agreement for the progress bar (``agr=-`` before any audit)."""
        agree = "-" if not self.audited else f"{self.agreement:.2f}"
        return {"lrn": str(self.decided) + ("!" if self.suspended else ""), "agr": agree}

    def state_dict(self) -> dict[str, Any]:
        return {
            "rng": self.rng.bit_generator.state,
            "models": {g: m.state_dict() for g, m in self.models.items()},
            "counts": [getattr(self, name) for name in COUNTS],
            "suspended": self.suspended,
            "recent": list(self.recent),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.rng.bit_generator.state = state["rng"]
        self.models = {}
        for group, model in state["models"].items():
            self.model(group).load_state_dict(model)
        for name, value in zip(COUNTS, state["counts"], strict=True):
            setattr(self, name, value)
        self.suspended = bool(state["suspended"])
        self.recent = [bool(a) for a in state["recent"]]
