"""How well a 10-seed 95 % interval of the seed mean covers, and how many seeds a claim needs:
``python -m magaisil.report.coverage`` prints both studies on synthetic seeds and the committed
numbers; ``--seeds <report>/seeds.csv`` runs them on a report's measured seeds (>= 30 per row).

Three intervals of a mean from n per-seed values: ``percentile``, rliable's stratified percentile bootstrap
(with one task the strata are that task, so it is the plain percentile bootstrap over seeds; what
:mod:`magaisil.report.robust` computes), ``t`` (Student's t, mean +- t_{n-1} s / sqrt(n)) and ``bca``
(Efron's bias-corrected and accelerated bootstrap, acceleration from the jackknife). Each is vectorised over
many samples at once, so a study of thousands of 10-seed draws takes seconds, not the hours rliable's
per-call bootstrap would.

- :func:`coverage`: iid draws of n seeds from a known distribution; how often the interval holds its mean.
- :func:`subset_coverage`: the issue's protocol on measured seeds: 10-seed subsets (without replacement) of
  >= 30 seeds of a row; how often the subset's interval holds the full set's mean. Subsets of a finite set
  vary less than fresh draws (finite-population factor sqrt((N - n) / (N - 1)), 0.83 at N = 30, n = 10),
  so this protocol *overstates* coverage; :func:`coverage` on a fitted distribution is the honest number.
- :func:`power` / :func:`seeds_needed`: the probability that a t interval excludes a threshold a true mean
  lies ``distance`` from, given the per-seed spread (noncentral t, exact for normal seeds), and the seeds
  that make it 80 %.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from scipy import stats

KINDS = ("percentile", "t", "bca")
REPS = 2000  # bootstrap resamples per interval, as magaisil.report.robust
CONFIDENCE = 0.95
CHUNK = 256  # samples bootstrapped at once (REPS x CHUNK x n indices in memory)


def _bootstrap_means(x: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """[m, reps] means of resamples (with replacement) of each row of ``x`` [m, n]."""
    m, n = x.shape
    idx = rng.integers(0, n, size=(m, reps, n))
    return np.take_along_axis(x[:, None, :], idx, axis=2).mean(axis=2)


def _quantiles(sorted_boot: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Per row the quantile ``q[row]`` of sorted bootstrap values (linear interpolation, NumPy's default)."""
    reps = sorted_boot.shape[1]
    pos = np.clip(q, 0.0, 1.0) * (reps - 1)
    lo = np.floor(pos).astype(int)
    hi = np.minimum(lo + 1, reps - 1)
    rows = np.arange(sorted_boot.shape[0])
    frac = pos - lo
    return sorted_boot[rows, lo] * (1 - frac) + sorted_boot[rows, hi] * frac


def intervals(
    samples: np.ndarray,
    kind: str,
    *,
    confidence: float = CONFIDENCE,
    reps: int = REPS,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the ``kind`` interval of the mean of each row of ``samples`` [m, n]."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    x = np.atleast_2d(np.asarray(samples, dtype=float))
    m, n = x.shape
    alpha = (1 - confidence) / 2
    mean = x.mean(axis=1)
    if kind == "t":
        half = stats.t.ppf(1 - alpha, n - 1) * x.std(axis=1, ddof=1) / math.sqrt(n)
        return mean - half, mean + half
    rng = np.random.default_rng(0) if rng is None else rng
    low, high = np.empty(m), np.empty(m)
    for start in range(0, m, CHUNK):
        part = slice(start, min(start + CHUNK, m))
        boot = np.sort(_bootstrap_means(x[part], reps, rng), axis=1)
        q = np.array([alpha, 1 - alpha])[None, :].repeat(boot.shape[0], axis=0)
        if kind == "bca":
            q = _bca_levels(x[part], boot, mean[part], alpha)
        low[part], high[part] = _quantiles(boot, q[:, 0]), _quantiles(boot, q[:, 1])
    return low, high


def _bca_levels(x: np.ndarray, boot: np.ndarray, mean: np.ndarray, alpha: float) -> np.ndarray:
    """Efron's adjusted quantile levels [m, 2]: bias z0 from the bootstrap, acceleration by jackknife."""
    n = x.shape[1]
    share = (boot < mean[:, None]).mean(axis=1)
    z0 = stats.norm.ppf(np.clip(share, 1 / (2 * boot.shape[1]), 1 - 1 / (2 * boot.shape[1])))
    jack = (x.sum(axis=1, keepdims=True) - x) / (n - 1)
    d = jack.mean(axis=1, keepdims=True) - jack
    denom = 6 * np.power((d**2).sum(axis=1), 1.5)
    a = np.divide((d**3).sum(axis=1), denom, out=np.zeros(len(x)), where=denom > 0)
    levels = []
    for z in (stats.norm.ppf(alpha), stats.norm.ppf(1 - alpha)):
        levels.append(stats.norm.cdf(z0 + (z0 + z) / (1 - a * (z0 + z))))
    return np.stack(levels, axis=1)


def coverage(
    draw: Callable[[np.random.Generator, tuple[int, int]], np.ndarray],
    true_mean: float,
    n: int = 10,
    trials: int = 4000,
    kinds: Sequence[str] = KINDS,
    seed: int = 0,
) -> dict[str, float]:
    """Fraction of ``trials`` iid n-seed draws whose interval contains ``true_mean``, per interval kind."""
    rng = np.random.default_rng(seed)
    x = draw(rng, (trials, n))
    out = {}
    for kind in kinds:
        low, high = intervals(x, kind, rng=rng)
        out[kind] = float(np.mean((low <= true_mean) & (true_mean <= high)))
    return out


def subset_coverage(
    values: Sequence[float], n: int = 10, subsets: int = 2000, kinds: Sequence[str] = KINDS, seed: int = 0
) -> dict[str, float]:
    """The issue's protocol: ``subsets`` n-seed subsets (without replacement) of ``values`` (>= 3 n seeds of
    a row); the fraction whose interval contains the mean of all ``values``, per interval kind."""
    pool = np.asarray(values, dtype=float)
    if len(pool) < 3 * n:
        raise ValueError(f"subset_coverage: needs >= {3 * n} seeds for {n}-seed subsets, got {len(pool)}")
    rng = np.random.default_rng(seed)
    picks = np.argsort(rng.random((subsets, len(pool))), axis=1)[:, :n]
    x, full = pool[picks], float(pool.mean())
    out = {}
    for kind in kinds:
        low, high = intervals(x, kind, rng=rng)
        out[kind] = float(np.mean((low <= full) & (full <= high)))
    return out


def power(sd: float, distance: float, n: int, confidence: float = CONFIDENCE) -> float:
    """P(the two-sided ``confidence`` t interval of n seeds lies wholly on the true mean's side of a
    threshold ``distance`` away), per-seed standard deviation ``sd``: noncentral t, exact for normal seeds."""
    if n < 2:
        return 0.0
    crit = stats.t.ppf(1 - (1 - confidence) / 2, n - 1)
    return float(stats.nct.sf(crit, n - 1, abs(distance) * math.sqrt(n) / sd))


def seeds_needed(
    sd: float, distance: float, target: float = 0.8, confidence: float = CONFIDENCE, most: int = 10_000
) -> int | None:
    """The fewest seeds whose t interval excludes the threshold with probability ``target`` (None: more
    than ``most``)."""
    for n in range(2, most + 1):
        if power(sd, distance, n, confidence) >= target:
            return n
    return None


def replicated_seeds_needed(
    sd: float, distance: float, target: float = 0.8, confidence: float = CONFIDENCE, most: int = 10_000
) -> int | None:
    """The fewest seeds (even, split in two halves) for which the replication protocol decides with
    probability ``target``: both halves' intervals exclude the threshold, P = power(N / 2)^2 (independent
    halves; the whole set's interval, narrower, then excludes it too in nearly every case)."""
    for half in range(2, most // 2 + 1):
        if power(sd, distance, half, confidence) ** 2 >= target:
            return 2 * half
    return None


def _left_skewed(sd: float, shape: float) -> Callable[[np.random.Generator, tuple[int, int]], np.ndarray]:
    """Minus a gamma variable (skewness -2 / sqrt(shape)) scaled to ``sd``, centred on 0: most seeds near the
    mean, a tail of seeds that learn worse (the committed per-seed returns' shape)."""
    scale = sd / math.sqrt(shape)
    return lambda rng, size: -(rng.gamma(shape, scale, size) - shape * scale)


# (claim, per-seed sd, distance of the mean from the threshold): the 10-seed numbers the 30-seed study
# started from
# (docs/results/paper_rows10/; sd from its 10-seed intervals, half-width ~ 1.96 sd sqrt(0.9) / sqrt(10)) and
# its reruns (seeds 0-9 on AVX2, seeds 10-19). The 30-seed rows: --seeds docs/results/paper/seeds_training.csv
CLAIMS = (
    ("claim 1 follower training, committed 143.0 vs 135.4", 5.0, 7.6),
    ("claim 1 follower training, AVX2 rerun 138.8 vs 135.4 (sd of its 10 seeds)", 6.5, 3.4),
    ("claim 1 follower training, fresh seeds 138.3 vs 135.4", 5.0, 2.9),
    ("claim 2 follower training, committed 143.0 - 0.95 x 151.1 = -0.6", 6.7, -0.6),
    ("claim 2 follower training, fresh seeds -7.9", 6.7, -7.9),
    ("claim 3 leader greedy, committed 141.0 vs 156.1 (level + 5 %)", 16.9, 15.1),
    ("claim 3 follower greedy, committed 129.8 vs 142.1 (level + 5 %)", 20.6, 12.3),
)


# The claims' thresholds as (claim, row, reference row or demonstrations, scale, sign): the distance of a
# measured mean from its threshold is sign x (mean(row) - scale x reference), so that it is positive where the
# claim holds (magaisil.report.verdicts states the rules).
MEASURED_CLAIMS = (
    ("claim 1", "magaisil-suboptimal", "suboptimal", 1.0, 1),
    ("claim 2", "magaisil-suboptimal", "magail-optimal", 0.95, 1),
    ("claim 3", "magail-suboptimal", "suboptimal", 1.05, -1),
    ("claim 4", "magail-optimal", "optimal", 0.95, 1),
)
MEASURES = (("training_return", ""), ("greedy_return", "task1"))


def measured_claims(
    table: dict[tuple[str, str, str, str], dict[int, float]], levels: dict[str, dict[str, float]]
) -> list[tuple[str, int, float, float]]:
    """(name, seeds, per-seed sd, distance to the threshold) of each claim, measure and agent the table
    holds; a difference of two rows counts as one sample of sd sqrt(sd_a^2 + scale^2 sd_b^2)."""
    from magaisil.envs.core import group_of  # torch: only for the measured study

    out = []
    for claim, row, ref, scale, sign in MEASURED_CLAIMS:
        for measure, task in MEASURES:
            for (label, t, m, agent), by_seed in table.items():
                if (label, t, m) != (row, task, measure):
                    continue
                a = np.array(list(by_seed.values()))
                other = table.get((ref, task, measure, agent))
                if other is not None:
                    b = np.array(list(other.values()))
                    sd = math.sqrt(a.var(ddof=1) + scale**2 * b.var(ddof=1))
                    distance = sign * (a.mean() - scale * b.mean())
                elif ref in levels:
                    sd, distance = (
                        float(a.std(ddof=1)),
                        sign * (a.mean() - scale * levels[ref][group_of(agent)]),
                    )
                else:
                    continue
                name = f"{claim} {agent} {measure.split('_')[0]}: {row} vs {scale:g} x {ref}"
                out.append((name, len(a), sd, float(distance)))
    return out


def measured(seeds_csv: str, n: int = 10) -> None:
    """The issue's protocol on a report's measured seeds: the coverage of n-seed subsets of each paper row,
    then each claim's power at n seeds and the seeds it needs, from the measured spread and effect."""
    from magaisil.cli import quiet_libraries
    from magaisil.report.rows import read_seed_table
    from magaisil.report.runs import demo_levels

    quiet_libraries()  # loading the demonstrations' stores would print torchrl's INFO lines
    table = read_seed_table(Path(seeds_csv))
    print(f"Coverage of {n}-seed 95 % intervals of the full set's mean ({seeds_csv}; 2000 subsets):")
    for (label, task, measure, agent), by_seed in table.items():
        if measure == "greedy_success" or (task not in ("", "task1")) or len(by_seed) < 3 * n:
            continue
        cov = subset_coverage(list(by_seed.values()), n)
        where = "training" if measure == "training_return" else "greedy Task I"
        print(
            f"  {label} {agent} {where} ({len(by_seed)} seeds): "
            + ", ".join(f"{k} {v:.3f}" for k, v in cov.items())
        )
    print(
        f"Power of the t interval at {n} seeds and at the measured N; seeds for 80 % power (alone / halves):"
    )
    for name, count, sd, distance in measured_claims(table, demo_levels("task1")):
        alone, both = seeds_needed(sd, distance), replicated_seeds_needed(sd, distance)
        print(
            f"  {name}: N={count}, sd {sd:.1f}, distance {distance:+.1f}: "
            f"power({n}) {power(sd, distance, n):.2f}, power({count}) {power(sd, distance, count):.2f}; "
            f"{alone} / {both} seeds"
        )


def synthetic() -> None:
    """Coverage of the three intervals at n = 10 (and 5, 20), then claims 1-3's power (committed numbers)."""
    sd = 6.0
    cases = {
        f"normal, sd {sd}": lambda rng, size: rng.normal(0.0, sd, size),
        f"left-skewed (gamma k=4, skew -1), sd {sd}": _left_skewed(sd, 4.0),
        f"left-skewed (gamma k=1, skew -2), sd {sd}": _left_skewed(sd, 1.0),
    }
    print("Coverage of the 95 % interval of the mean (iid draws, 4000 trials, 2000 resamples):")
    for name, draw in cases.items():
        for n in (5, 10, 20):
            cov = coverage(draw, 0.0, n)
            print(f"  {name}, n={n}: " + ", ".join(f"{k} {v:.3f}" for k, v in cov.items()))
    pop = np.random.default_rng(1).normal(0.0, sd, 30)
    sub = subset_coverage(pop, 10)
    print("  issue protocol (10 of 30 normal seeds): " + ", ".join(f"{k} {v:.3f}" for k, v in sub.items()))
    print("Seeds for an 80 % chance that the t interval excludes the threshold (alone / replicated halves):")
    for name, spread, distance in CLAIMS:
        alone, both = seeds_needed(spread, distance), replicated_seeds_needed(spread, distance)
        at10 = power(spread, distance, 10)
        print(f"  {name}: sd {spread:.1f}, distance {distance:+.1f}: power(10) {at10:.2f}, {alone} / {both}")


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m magaisil.report.coverage", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--seeds", help="a report's seeds.csv: the study on its measured seeds instead")
    parser.add_argument("--n", type=int, default=10, help="the seeds of one study (default 10)")
    args = parser.parse_args(argv)
    if args.n < 2:
        parser.error("--n must be >= 2")
    measured(args.seeds, args.n) if args.seeds else synthetic()


if __name__ == "__main__":
    main()
