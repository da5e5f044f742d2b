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
