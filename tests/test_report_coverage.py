"""The coverage study and the power estimate (magaisil/report/coverage.py), and the report's default interval
of a seed mean (Student's t, magaisil/report/robust.py). Coverage is a Monte-Carlo fraction: each bound
below sits at least 3 standard errors (sqrt(p (1 - p) / trials)) from the value the study measured."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from magaisil.report import robust
from magaisil.report.coverage import (
    coverage,
    intervals,
    power,
    replicated_seeds_needed,
    seeds_needed,
    subset_coverage,
)
from magaisil.report.rows import difference, summarize

VALUES = [139.0, 138.0, 137.0, 133.0, 130.0, 136.0, 136.0, 147.0, 141.0, 152.0]  # AVX2 seeds 0-9


def normal(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    return rng.normal(0.0, 6.0, size)


def test_the_three_intervals_are_the_reference_ones() -> None:
    """t: scipy's; percentile: rliable's (what robust.py computes) and BCa: scipy's, within the bootstrap's
    own Monte-Carlo spread (2000 resamples: a few % of the interval's width)."""
    x = np.asarray(VALUES)[None, :]
    low, high = intervals(x, "t")
    ref = stats.t.interval(0.95, len(VALUES) - 1, loc=np.mean(VALUES), scale=stats.sem(VALUES))
    assert (low[0], high[0]) == pytest.approx(ref, rel=1e-12)
    width = ref[1] - ref[0]
    _, mean = robust.iqm_and_mean(VALUES, "percentile")
    low, high = intervals(x, "percentile")
    assert abs(low[0] - mean.low) < 0.05 * width and abs(high[0] - mean.high) < 0.05 * width
    bca = stats.bootstrap((VALUES,), np.mean, method="BCa", n_resamples=20000, random_state=0)
    low, high = intervals(x, "bca")
    ci = bca.confidence_interval
    assert abs(low[0] - ci.low) < 0.05 * width and abs(high[0] - ci.high) < 0.05 * width
    with pytest.raises(ValueError, match="kind must be one of percentile, t, bca, got 'z'"):
        intervals(x, "z")


def test_the_percentile_bootstrap_under_covers_at_ten_seeds() -> None:
    """Normal seeds, n = 10: the t interval covers ~95 % (measured 0.947), the percentile bootstrap ~90 %
    (0.901); 2000 trials, standard error ~0.006."""
    cov = coverage(normal, 0.0, n=10, trials=2000, kinds=("percentile", "t"))
    assert 0.93 <= cov["t"] <= 0.965
    assert 0.87 <= cov["percentile"] <= 0.925 and cov["percentile"] < cov["t"] - 0.02


def test_the_subset_protocol_needs_thirty_seeds() -> None:
    with pytest.raises(ValueError, match="subset_coverage: needs >= 30 seeds for 10-seed subsets, got 10"):
        subset_coverage(VALUES)
    pool = np.random.default_rng(1).normal(0.0, 6.0, 30)
    cov = subset_coverage(pool, 10, subsets=2000, kinds=("percentile", "t"))
    # 10 of 30 vary less than fresh draws (finite-population factor 0.83): the protocol overstates coverage,
    # measured 0.927 / 0.963 against fresh draws' 0.901 / 0.947 (the test above)
    assert cov["percentile"] >= 0.915 and cov["t"] >= 0.955


def test_power_matches_a_simulation_and_seeds_needed_is_the_fewest() -> None:
    sd, distance = 5.0, 2.9  # claim 1's follower on the fresh seeds: 138.3 vs the demos' 135.4
    n = seeds_needed(sd, distance)
    assert power(sd, distance, n) >= 0.8 > power(sd, distance, n - 1)
    rng = np.random.default_rng(0)
    x = rng.normal(135.4 + distance, sd, (4000, n))
    low, _ = intervals(x, "t")
    assert np.mean(low > 135.4) == pytest.approx(power(sd, distance, n), abs=0.03)
    assert power(sd, -distance, n) == power(sd, distance, n)  # a "no" needs the same seeds as a "yes"
    both = replicated_seeds_needed(sd, distance)
    assert both % 2 == 0 and both > n and power(sd, distance, both // 2) ** 2 >= 0.8


def test_the_reports_mean_interval_is_t_by_default() -> None:
    """conf/report/statistics.yaml: t (Welch's for a difference); percentile stays rliable's."""
    assert robust.MEAN_INTERVAL == "t" and robust.interval_name() == "Student-t"
    s = summarize(VALUES)
    ref = stats.t.interval(0.95, len(VALUES) - 1, loc=np.mean(VALUES), scale=stats.sem(VALUES))
    assert (s.low, s.high) == pytest.approx(ref, rel=1e-12)
    other = [146.0, 139.0, 136.0, 143.0, 145.0, 152.0, 141.0, 136.0, 146.0, 142.0]
    d = difference(summarize(VALUES), summarize(other), 0.95)
    a, b = np.asarray(VALUES), 0.95 * np.asarray(other)
    welch = stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert (d.mean, d.low, d.high) == pytest.approx((a.mean() - b.mean(), welch.low, welch.high), rel=1e-12)
    assert summarize(VALUES, interval="percentile").low > s.low  # the bootstrap's narrower interval


def test_the_interval_option_is_validated(tmp_path) -> None:
    path = tmp_path / "statistics.yaml"
    path.write_text("mean_interval: bca\n")
    with pytest.raises(ValueError, match="mean_interval must be one of t, percentile, got 'bca'"):
        robust.load_mean_interval(path)


def test_a_success_rates_t_interval_stays_in_its_range() -> None:
    from magaisil.report.robust import iqm_and_mean

    free = iqm_and_mean([0.0, 1.0], interval="t")[1]
    cut = iqm_and_mean([0.0, 1.0], interval="t", bounds=(0.0, 1.0))[1]
    assert free.low < -1 and free.high > 2  # t_1 with two seeds: far outside [0, 1]
    assert (cut.point, cut.low, cut.high) == (0.5, 0.0, 1.0)


def test_the_seed_table_round_trips_and_the_measured_claims_read_it(tmp_path, capsys) -> None:
    """seeds.csv holds every per-seed value behind the report's intervals (greedy return and success per task,
    the training return once per row); the measured study reads the claims' distances and spreads from it."""
    from test_report_replication import LEVELS, row

    from magaisil.report.coverage import measured_claims
    from magaisil.report.rows import read_seed_table, write_seed_table

    rng = np.random.default_rng(3)
    leader, follower = (150.0 + rng.normal(0, 5, 30)).tolist(), (141.0 + rng.normal(0, 4, 30)).tolist()
    ours = row("magaisil-suboptimal", leader, follower, won=[5] * 29 + [4])
    other = row("magail-optimal", [200.0 + 2 * i for i in range(30)], [180.0] * 15 + [182.0] * 15)
    path = write_seed_table([ours, other], tmp_path / "seeds.csv")
    table = read_seed_table(path)
    assert table[("magaisil-suboptimal", "task1", "greedy_return", "leader_0")] == dict(enumerate(leader))
    assert table[("magaisil-suboptimal", "", "training_return", "follower_0")] == dict(enumerate(follower))
    assert table[("magaisil-suboptimal", "task1", "greedy_success", "")][29] == 0.8
    assert len(table) == 2 * 6  # per row: 2 agents x (greedy, training) + success + its episode count
    claims = {name: (n, sd, d) for name, n, sd, d in measured_claims(table, LEVELS)}
    n, sd, d = claims["claim 1 follower_0 training: magaisil-suboptimal vs 1 x suboptimal"]
    assert (n, sd, d) == (
        30,
        pytest.approx(np.std(follower, ddof=1)),
        pytest.approx(np.mean(follower) - 140.0),
    )
    n, sd, d = claims["claim 2 leader_0 greedy: magaisil-suboptimal vs 0.95 x magail-optimal"]
    ref = np.array([200.0 + 2 * i for i in range(30)])
    assert d == pytest.approx(np.mean(leader) - 0.95 * ref.mean())
    assert sd == pytest.approx(np.sqrt(np.var(leader, ddof=1) + 0.95**2 * ref.var(ddof=1)))
    n, sd, d = claims["claim 4 follower_0 training: magail-optimal vs 0.95 x optimal"]
    assert d == pytest.approx(181.0 - 0.95 * 180.0)
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="bad.csv: not a report's seeds.csv"):
        read_seed_table(tmp_path / "bad.csv")
    from magaisil.report.coverage import main

    main(["--seeds", str(path)])  # the measured study: the shipped demonstrations' levels
    out = capsys.readouterr().out
    assert "magaisil-suboptimal follower_0 training (30 seeds): percentile 0." in out
    assert "claim 1 follower_0 training: magaisil-suboptimal vs 1 x suboptimal: N=30" in out
    assert "INFO" not in out + capsys.readouterr().err  # nothing else chatters
