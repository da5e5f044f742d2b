"""magaisil.plotting.curves: learning curves' means, bands, demonstration levels, smoothing and pool swaps."""

from __future__ import annotations

import numpy as np
import pytest
from plotting_episodes import is_red, lines_by_gid

from magaisil.plotting import plot_learning_curves


def test_learning_curves_mean_band_and_levels() -> None:
    curves = {"MAGAISIL": np.array([[1.0, 2.0, 3.0, 4.0], [3.0, 4.0, 5.0, 6.0]]), "MAGAIL": np.arange(4.0)}
    fig = plot_learning_curves(
        curves, agent_label="leader AUV", levels={"optimal demos": 210.0, "sub-optimal demos": 150.0}
    )
    (ax,) = fig.axes
    means = {line.get_gid(): line for line in lines_by_gid(ax, "mean:")}
    np.testing.assert_allclose(means["mean:MAGAISIL"].get_ydata(), [2.0, 3.0, 4.0, 5.0])
    np.testing.assert_allclose(means["mean:MAGAIL"].get_ydata(), np.arange(4.0))
    assert len(ax.collections) == 2
    band = [c for c in ax.collections if c.get_gid() == "band:MAGAISIL"][0]
    half = 12.7062 * np.std([1.0, 3.0], ddof=1) / np.sqrt(2)
    ys = band.get_paths()[0].vertices[:, 1]
    assert ys.max() == pytest.approx(5.0 + half, abs=1e-3) and ys.min() == pytest.approx(2.0 - half, abs=1e-3)
    single = [c for c in ax.collections if c.get_gid() == "band:MAGAIL"][0].get_paths()[0].vertices
    assert np.isfinite(single).all()
    levels = lines_by_gid(ax, "level:")
    assert [line.get_ydata()[0] for line in levels] == [210.0, 150.0] and all(is_red(line) for line in levels)
    assert "leader AUV" in ax.get_title()
    assert {"MAGAISIL (n=2)", "optimal demos (210.0)"} <= {t.get_text() for t in ax.get_legend().get_texts()}
    assert ax.get_legend().get_title().get_text() == "mean over seeds, 95% CI"


def test_a_single_runs_curve_claims_no_interval_and_marks_the_pool_swaps() -> None:
    fig = plot_learning_curves(
        {"magaisil": np.arange(30.0)}, agent_label="leader_0", smooth=10, swaps=[7, 19]
    )
    (ax,) = fig.axes
    assert ax.get_legend().get_title().get_text() == "one run, 10-episode moving average"
    marks = lines_by_gid(ax, "swap:")
    assert [line.get_xdata()[0] for line in marks] == [7.0, 19.0]
    assert "pool swap (2)" in {t.get_text() for t in ax.get_legend().get_texts()}


def test_learning_curves_smoothing_and_errors() -> None:
    fig = plot_learning_curves({"a": np.array([[0.0, 3.0, 6.0, 0.0]])}, agent_label="follower", smooth=2)
    np.testing.assert_allclose(lines_by_gid(fig.axes[0], "mean:")[0].get_ydata(), [0.0, 1.5, 4.5, 3.0])
    with pytest.raises(ValueError, match="n_seeds, n_episodes"):
        plot_learning_curves({"a": np.zeros((2, 3, 4))}, agent_label="leader")
    with pytest.raises(ValueError, match="smooth"):
        plot_learning_curves({"a": np.zeros((2, 3))}, agent_label="leader", smooth=0)
