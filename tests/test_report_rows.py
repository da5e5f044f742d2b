"""magaisil.report.rows: a row's summaries and differences are rliable's bootstrap estimates; curves are
stacked over seeds and read for the first episode reaching a level."""

from __future__ import annotations

import numpy as np
import pytest

from magaisil.report import difference, first_reached, stack_curves, summarize

pytestmark = pytest.mark.usefixtures("percentile_intervals")  # rliable's percentile interval (conftest.py)


def test_summaries_are_rliables_bootstrap_estimates() -> None:
    """Mean and IQM with rliable's stratified-bootstrap 95 % intervals (the reference implementation, same
    seeded resampling); an outlying seed moves the mean, not the IQM."""
    from rliable import library, metrics

    from magaisil.report.robust import REPS, SEED

    values = [float(v) for v in range(1, 10)] + [1000.0]
    s = summarize(values)
    assert (s.mean, s.n) == (104.5, 10)
    assert s.iqm.point == pytest.approx(5.5)  # 25 % trimmed mean of 1..9, 1000: the middle 3..8
    np.random.seed(SEED)  # arch draws from NumPy's global generator too (robust seeds it the same way)
    point, ci = library.get_interval_estimates(
        {"x": np.asarray(values)[:, None]},
        lambda x: np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)]),
        reps=REPS,
        random_state=np.random.RandomState(SEED),
    )
    assert (s.iqm.low, s.low) == pytest.approx(tuple(ci["x"][0]))
    assert (s.iqm.high, s.high) == pytest.approx(tuple(ci["x"][1]))
    assert s.low < s.mean < s.high and s.iqm.low <= 5.5 <= s.iqm.high < s.high
    one = summarize([148.7])
    assert (one.mean, one.half, one.n, one.iqm.point) == (148.7, 0.0, 1, 148.7)
    assert summarize([float("nan")]).n == 0


def test_stacked_curves_pad_or_cut_at_the_shortest_seed() -> None:
    """Seeds run slightly different episode counts; the figures stop where the shortest seed stops."""
    curves = [np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0])]
    np.testing.assert_array_equal(stack_curves(curves), [[1.0, 2.0, 3.0], [4.0, 5.0, np.nan]])
    np.testing.assert_array_equal(stack_curves(curves, shortest=True), [[1.0, 2.0], [4.0, 5.0]])


def test_first_reached_reads_the_50_episode_training_mean() -> None:
    """The 50-episode moving average of 0, 10, 20, ... at episode k <= 50 is 5 (k - 1): 50 at k = 11."""
    curves = np.array([np.arange(80) * 10.0, np.arange(80) * 10.0])
    assert first_reached(curves, 50.0) == 11
    # Past the window the mean trails: 10 (k - 1) - 245 at k > 50, so 600 is first reached at k = 86.
    assert first_reached(np.arange(100) * 10.0, 600.0) == 86
    assert first_reached(curves, 1e9) is None


def test_difference_is_rliables_bootstrap_interval() -> None:
    """The interval of mean(a) - scale * mean(b) is rliable's stratified bootstrap over both rows' seeds."""
    from rliable import library

    from magaisil.report.robust import REPS, SEED

    a, b = [1.0, 2.0, 3.0, 5.0], [0.0, 0.5, 1.0, 0.25]
    for scale in (1.0, 0.95):
        d = difference(summarize(a), summarize(b), scale)
        np.random.seed(SEED)
        _, ci = library.get_interval_estimates(
            {"d": (np.asarray(a)[:, None], np.asarray(b)[:, None])},
            lambda u, v, scale=scale: np.array([u.mean() - scale * v.mean()]),
            reps=REPS,
            random_state=np.random.RandomState(SEED),
        )
        assert d.mean == pytest.approx(np.mean(a) - scale * np.mean(b))
        assert (d.low, d.high) == pytest.approx((ci["d"][0][0], ci["d"][1][0]))
        assert d.low < d.mean < d.high
    one = difference(summarize([4.0]), summarize([1.0]))
    assert (one.mean, one.low, one.high) == (3.0, 3.0, 3.0)
