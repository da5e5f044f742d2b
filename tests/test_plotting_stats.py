"""magaisil.plotting.stats: Student's t intervals of the mean over seeds, against printed t tables."""

from __future__ import annotations

import numpy as np
import pytest

from magaisil.plotting import mean_confidence_interval


def test_mean_confidence_interval_known_numbers() -> None:
    mean, low, high = mean_confidence_interval(np.array([1.0, 2.0, 3.0]))
    assert mean == pytest.approx(2.0)
    assert high - mean == pytest.approx(4.303 / np.sqrt(3), abs=1e-3)
    assert mean - low == pytest.approx(2.484, abs=1e-3)
    seeds = np.array([[1.0, 10.0], [2.0, 10.0], [3.0, 10.0]])
    mean, low, high = mean_confidence_interval(seeds.T, axis=1)
    np.testing.assert_allclose(mean, [2.0, 10.0])
    np.testing.assert_allclose(high - low, [2 * 2.4842, 0.0], atol=1e-3)
    single = mean_confidence_interval(np.array([[4.0, 5.0]]))
    for part in single:
        np.testing.assert_array_equal(part, [4.0, 5.0])
    mean, low, high = mean_confidence_interval(np.array([[1.0, np.nan], [3.0, 7.0]]), confidence=0.9)
    np.testing.assert_allclose(mean, [2.0, 7.0])
    assert high[0] - mean[0] == pytest.approx(6.3138 * 1.0, abs=1e-3) and high[1] == 7.0
    with pytest.raises(ValueError, match="confidence"):
        mean_confidence_interval(np.ones(3), confidence=95)


def test_mean_confidence_interval_uses_t_tables_for_many_seeds() -> None:
    """t(0.975, 9) = 2.2622 and t(0.95, 29) = 1.6991 (printed tables): the half-widths of 10 and 30 seeds."""
    rng = np.random.default_rng(0)
    for n, confidence, tq in ((10, 0.95, 2.2622), (30, 0.9, 1.6991)):
        x = rng.normal(size=n)
        mean, low, high = mean_confidence_interval(x, confidence)
        assert high - mean == pytest.approx(tq * x.std(ddof=1) / np.sqrt(n), rel=1e-4)
        assert mean - low == pytest.approx(high - mean)
