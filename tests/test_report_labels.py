"""magaisil.report.labels: every planned row has a title and a learning-curve figure."""

from __future__ import annotations

from magaisil.report import ORDER, title
from magaisil.report.labels import NOISE, SIL, SIL_OPT, SIL_SUB, curve_figures


def test_every_planned_row_has_a_title_and_a_curve_figure() -> None:
    """The experiment's rows in order, each in a learning-curve figure; an unknown label appears as itself."""
    assert ORDER[:3] == (SIL, SIL_SUB, SIL_OPT) and len(ORDER) == 12 and ORDER[-3:] == NOISE
    figures = curve_figures([*ORDER, "my_algo-optimal"])
    assert set(figures) == {"paper", "ablations", "noise", "other"}
    assert {k for rows in figures.values() for k in rows} == {*ORDER, "my_algo-optimal"}
    assert figures["other"] == ["my_algo-optimal"] and title("my_algo-optimal") == "my_algo-optimal"
    assert list(curve_figures([SIL, SIL_OPT])) == ["paper"]
