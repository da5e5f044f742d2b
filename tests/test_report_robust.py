"""magaisil.report.robust: the probability of improvement on rows whose answer is known."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.usefixtures("percentile_intervals")  # rliable's percentile interval (conftest.py)


def test_probability_of_improvement_on_known_rows() -> None:
    """Every seed of a beats every seed of b: P = 1 with a degenerate interval; identical rows: 0.5."""
    from magaisil.report.robust import probability_of_improvement

    better = probability_of_improvement([10.0, 11.0, 12.0, 13.0], [1.0, 2.0, 3.0, 4.0])
    assert (better.point, better.low, better.high, better.n) == (1.0, 1.0, 1.0, 4)
    same = probability_of_improvement([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    assert same.point == pytest.approx(0.5) and same.low < 0.5 < same.high


def test_the_bootstrap_statistics_are_rliables_to_the_bit() -> None:
    """The IQM and P(X > Y) that the bootstrap calls per resample are rliable's metrics, computed without
    scipy's per-call dispatch: equal bit for bit on 600 random rows of 1-30 seeds, ties and equal rows
    included, so every committed interval is unchanged."""
    import numpy as np
    from rliable import metrics

    from magaisil.report.robust import improvement, interquartile_mean

    rng = np.random.default_rng(1)
    for trial in range(600):
        n, m = (int(k) for k in rng.integers(1, 31, size=2))
        if trial % 3 == 0:  # few distinct values: many ties
            x, y = (
                rng.integers(0, 5, size=(n, 1)).astype(float),
                rng.integers(0, 5, size=(m, 1)).astype(float),
            )
        else:
            x, y = rng.normal(150.0, 10.0, size=(n, 1)), rng.normal(150.0, 10.0, size=(m, 1))
        if trial % 7 == 0:
            y = x.copy()
        assert (
            np.float64(improvement(x, y)).tobytes()
            == np.float64(metrics.probability_of_improvement(x, y)).tobytes()
        )
        assert np.float64(interquartile_mean(x)).tobytes() == np.float64(metrics.aggregate_iqm(x)).tobytes()
