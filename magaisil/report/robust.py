"""Robust aggregates over seeds with rliable (Agarwal et al. 2021, "Deep RL at the Edge of the Statistical
Precipice"): the interquartile mean (IQM) with its stratified-bootstrap 95 % confidence interval, the mean
with its 95 % interval, the probability of improvement P(X > Y) with its interval, and IQM learning curves
with bootstrap bands.

The mean's interval (and a difference of means') is Student's t by default, ``mean_interval`` in
``conf/report/statistics.yaml``: at 10 seeds rliable's percentile bootstrap covers the mean 90 % of the time
where it claims 95 % (normal seeds; 88-89 % for left-skewed ones), the t interval 95 % (94 % skewed), and
BCa no better than the percentile one (:mod:`magaisil.report.coverage`). ``percentile`` gives
rliable's interval, what the reports committed before that change show.

Every function takes per-seed values (one score per run: the report has one task per figure), so the
bootstrap resamples seeds. The resampling is seeded (:data:`SEED`, NumPy's global generator restored after
each call), so a report is reproducible.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

REPS = 2000  # bootstrap resamples per interval (rliable's default is 50,000; 2,000 keeps the report fast)
CONFIDENCE = 0.95
SEED = 0
MEAN_INTERVALS = ("t", "percentile")
CONF = Path(__file__).resolve().parents[2] / "conf" / "report" / "statistics.yaml"


def load_mean_interval(path: Path = CONF) -> str:
    """``mean_interval`` of ``conf/report/statistics.yaml``: t (default) or percentile (rliable's)."""
    cfg = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    kind = str(cfg.get("mean_interval", "t"))
    if kind not in MEAN_INTERVALS:
        raise ValueError(f"{path}: mean_interval must be one of {', '.join(MEAN_INTERVALS)}, got {kind!r}")
    return kind


MEAN_INTERVAL = load_mean_interval()


def interval_name(kind: str | None = None) -> str:
    """How the report names the mean's interval."""
    kind = kind or MEAN_INTERVAL
    return "Student-t" if kind == "t" else "stratified-bootstrap"


def _kind(kind: str | None) -> str:
    kind = kind or MEAN_INTERVAL
    if kind not in MEAN_INTERVALS:
        raise ValueError(f"mean interval must be one of {', '.join(MEAN_INTERVALS)}, got {kind!r}")
    return kind


def t_interval(values: Sequence[float], confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Student's t interval of the mean: mean +- t_{n-1} s / sqrt(n)."""
    from scipy import stats

    x = np.asarray(values, dtype=float)
    half = stats.t.ppf(0.5 + confidence / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
    return float(x.mean() - half), float(x.mean() + half)


def welch_interval(
    x: Sequence[float], y: Sequence[float], scale: float = 1.0, confidence: float = CONFIDENCE
) -> tuple[float, float]:
    """Welch's t interval of ``mean(x) - scale * mean(y)`` (unequal variances, Satterthwaite's df)."""
    from scipy import stats

    a, b = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    va, vb = a.var(ddof=1) / len(a), scale**2 * b.var(ddof=1) / len(b)
    point = float(a.mean() - scale * b.mean())
    if va + vb == 0:
        return point, point
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    half = float(stats.t.ppf(0.5 + confidence / 2, df) * math.sqrt(va + vb))
    return point - half, point + half


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its stratified-bootstrap interval; ``n`` runs behind it."""

    point: float
    low: float
    high: float
    n: int

    def text(self, digits: int = 1) -> str:
        return f"{self.point:.{digits}f} [{self.low:.{digits}f}, {self.high:.{digits}f}]"


NONE = Estimate(float("nan"), float("nan"), float("nan"), 0)


def _estimates(scores: dict, func, reps: int = REPS) -> tuple[dict, dict]:
    """``rliable.library.get_interval_estimates``, reproducible: arch's bootstrap also draws from NumPy's
    global generator, so that one is seeded for the call and restored after it."""
    from rliable import library

    # arch warns that it will prefer a numpy Generator some day; rliable passes this RandomState through
    warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
    saved = np.random.get_state()
    np.random.seed(SEED)
    try:
        return library.get_interval_estimates(
            scores,
            func,
            reps=reps,
            confidence_interval_size=CONFIDENCE,
            random_state=np.random.RandomState(SEED),
        )
    finally:
        np.random.set_state(saved)


def interquartile_mean(scores: np.ndarray) -> float:
    """rliable's ``aggregate_iqm`` (``scipy.stats.trim_mean(scores, 0.25, axis=None)``) with the same
    partition and mean, so the same bits, without scipy's per-call dispatch: the bootstrap calls it
    thousands of times per interval, and the dispatch was ~90 % of a report's statistics time."""
    a = np.asarray(scores, dtype=float).ravel()
    low = int(0.25 * a.size)
    high = a.size - low
    return np.mean(np.partition(a, (low, high - 1))[low:high])


def improvement(scores_x: np.ndarray, scores_y: np.ndarray) -> float:
    """rliable's ``probability_of_improvement`` (Mann-Whitney U / (n m) per task, averaged), counted over
    pairs instead of through ``scipy.stats.mannwhitneyu``: U is a sum of halves and ones either way, exact
    in float64, so the value is the same bits (tested), at a fraction of the cost per bootstrap sample."""
    out = []
    for task in range(scores_x.shape[1]):
        x, y = scores_x[:, task], scores_y[:, task]
        if np.array_equal(x, y):
            out.append(0.5)
            continue
        greater = np.count_nonzero(x[:, None] > y[None, :])
        ties = np.count_nonzero(x[:, None] == y[None, :])
        out.append((greater + 0.5 * ties) / (len(x) * len(y)))
    return np.mean(out)


def _scores(values: Sequence[float]) -> np.ndarray:
    return np.asarray(values, dtype=float).reshape(-1, 1)  # [runs, 1 task]


def iqm_and_mean(
    values: Sequence[float], interval: str | None = None, bounds: tuple[float, float] | None = None
) -> tuple[Estimate, Estimate]:
    """IQM with its 95 % stratified-bootstrap interval and mean with its 95 % ``interval`` (t or
    percentile; default :data:`MEAN_INTERVAL`); zero width for a single seed: nothing to resample.
    ``bounds``: the range of a bounded quantity (a success rate: 0, 1), to which the t interval, which
    knows no range, is cut (with two seeds it can otherwise read [-585 %, 685 %])."""
    from rliable import metrics

    kind = _kind(interval)
    x = _scores(values)
    n = x.shape[0]
    if n == 0:
        return NONE, NONE
    if n == 1:
        v = float(x[0, 0])
        return Estimate(v, v, v, 1), Estimate(v, v, v, 1)

    def both(s: np.ndarray) -> np.ndarray:
        return np.array([interquartile_mean(s), metrics.aggregate_mean(s)])

    point, ci = _estimates({"x": x}, both)
    (iqm, mean), ((iqm_lo, mean_lo), (iqm_hi, mean_hi)) = point["x"], ci["x"]
    if kind == "t":
        mean_lo, mean_hi = t_interval(x[:, 0])
        if bounds is not None:
            mean_lo, mean_hi = max(mean_lo, bounds[0]), min(mean_hi, bounds[1])
    return Estimate(float(iqm), float(iqm_lo), float(iqm_hi), n), Estimate(
        float(mean), float(mean_lo), float(mean_hi), n
    )


def mean_difference(
    x: Sequence[float],
    y: Sequence[float],
    scale: float = 1.0,
    interval: str | None = None,
    bounds: tuple[float, float] | None = None,
) -> Estimate:
    """``mean(x) - scale * mean(y)`` with its 95 % interval: Welch's t over all seeds of each row, or
    (``percentile``) rliable's stratified bootstrap, both rows' seeds resampled, cut to the shorter row as
    :func:`probability_of_improvement`; one seed each: no spread. ``bounds``: the range of the difference
    (two success rates: -1, 1), to which the t interval is cut."""
    n = min(len(x), len(y))
    if n == 0:
        return NONE
    if _kind(interval) == "t" and n >= 2:
        point = float(np.mean(x) - scale * np.mean(y))
        lo, hi = welch_interval(x, y, scale)
        if bounds is not None:
            lo, hi = max(lo, bounds[0]), min(hi, bounds[1])
        return Estimate(point, lo, hi, n)
    a, b = _scores(list(x)[:n]), _scores(list(y)[:n])
    point = float(a.mean() - scale * b.mean())
    if n == 1:
        return Estimate(point, point, point, 1)
    _, ci = _estimates({"d": (a, b)}, lambda u, v: np.array([u.mean() - scale * v.mean()]))
    (lo,), (hi,) = ci["d"]
    return Estimate(point, float(lo), float(hi), n)


def probability_of_improvement(x: Sequence[float], y: Sequence[float]) -> Estimate:
    """P(X > Y) of a run of X over a run of Y (ties count half), with its 95 % bootstrap interval.

    rliable resamples both rows' seeds; it needs as many runs of each, so the longer row is cut to the
    shorter one's seeds (in order). Fewer than two runs each: no estimate."""
    n = min(len(x), len(y))
    if n < 2:
        return NONE
    a, b = _scores(list(x)[:n]), _scores(list(y)[:n])
    point, ci = _estimates({"xy": (a, b)}, improvement)
    (lo,), (hi,) = ci["xy"]
    return Estimate(float(point["xy"]), float(lo), float(hi), n)


def iqm_curve(curves: np.ndarray, every: int = 10) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """IQM over seeds of learning curves ``[seeds, episodes]`` at every ``every``-th episode, with 95 %
    stratified-bootstrap bands: (episodes, iqm, low, high)."""
    curves = np.asarray(curves, dtype=float)
    points = np.arange(0, curves.shape[1], every)
    if curves.shape[0] < 2:
        values = curves[0, points] if curves.shape[0] else np.full(points.shape, np.nan)
        return points, values, values, values

    def per_point(s: np.ndarray) -> np.ndarray:  # s: [runs, points]
        return np.array([interquartile_mean(s[:, j]) for j in range(s.shape[1])])

    point, ci = _estimates({"c": curves[:, points]}, per_point, reps=max(200, REPS // 10))
    return points, point["c"], ci["c"][0], ci["c"][1]
