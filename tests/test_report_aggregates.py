"""magaisil.report.aggregates: the robust-aggregate section on rows whose answers are known (IQM and mean
per row, the probability of improvement of each comparison present, their figures)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from report_fixtures import AGENTS, LEVELS, PNG, synthetic

from magaisil.report import Job, Run
from magaisil.report.aggregates import COMPARISONS, improvements, section, write_figures
from magaisil.report.labels import SIL, SIL_OPT, SIL_SUB, title


def rows_of_known_answers() -> list:
    """Greedy leader returns: MAGAISIL beats MAGAIL-sub on every pair of seeds, and beats MAGAIL-opt on 3 of
    the 9 pairs; training returns reversed for the leader, so the two measures must not be swapped."""
    sil = synthetic(SIL, [10.0, 20.0, 30.0], [5.0, 5.0, 5.0], train=([1.0, 2.0, 3.0], [5.0, 5.0, 5.0]))
    sub = synthetic(SIL_SUB, [1.0, 2.0, 3.0], [5.0, 5.0, 5.0], train=([10.0, 20.0, 30.0], [5.0, 5.0, 5.0]))
    opt = synthetic(SIL_OPT, [15.0, 25.0, 35.0], [5.0, 5.0, 5.0])
    elsewhere = synthetic(SIL, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], task="task2")  # not Task I: ignored
    return [sil, sub, opt, elsewhere]


def test_probability_of_improvement_of_each_comparison_present() -> None:
    """Only the two comparisons whose rows are present, per agent and measure; P from the pairs of seeds."""
    found = {(name, agent, what): p for name, agent, what, p in improvements(rows_of_known_answers())}
    pool, opt = COMPARISONS[0][0], COMPARISONS[1][0]
    assert list(found) == [(n, a, w) for n in (pool, opt) for a in AGENTS for w in ("greedy", "training")]
    wins = found[(pool, "leader_0", "greedy")]  # 10, 20, 30 against 1, 2, 3: every pair
    assert (wins.point, wins.low, wins.high, wins.n) == (1.0, 1.0, 1.0, 3)
    loses = found[(pool, "leader_0", "training")]  # 1, 2, 3 against 10, 20, 30: no pair
    assert (loses.point, loses.low, loses.high) == (0.0, 0.0, 0.0)
    third = found[(opt, "leader_0", "greedy")]  # 10, 20, 30 against 15, 25, 35: 20 > 15, 30 > 15, 30 > 25
    assert third.point == pytest.approx(1 / 3) and third.low < 1 / 3 < third.high
    ties = found[(pool, "follower_0", "greedy")]  # every pair a tie: half
    assert ties.point == 0.5


def test_no_comparison_without_both_rows_and_none_for_one_seed() -> None:
    one_row = [synthetic(SIL, [10.0, 20.0, 30.0], [5.0, 5.0, 5.0])]
    assert improvements(one_row) == []
    single = [synthetic(SIL, [10.0], [5.0]), synthetic(SIL_SUB, [1.0], [5.0])]
    assert all(p.n == 0 for *_, p in improvements(single))  # rliable needs two runs of each


def test_section_tabulates_iqm_and_mean_and_links_the_figures(tmp_path: Path) -> None:
    """Equal seeds give degenerate intervals, so every cell is known; a missing agent reads n/a."""
    flat = synthetic(SIL, [150.0, 150.0, 150.0], [140.0, 140.0, 140.0], train=([120.0] * 3, [130.0] * 3))
    partial = synthetic(SIL_SUB, [100.0, 100.0], [90.0, 90.0])
    del partial.returns["follower_0"]
    figure = tmp_path / "out" / "robust_final_returns.png"
    lines = section([flat, partial], [figure], tmp_path / "out")
    assert lines[0] == "## Robust aggregates (rliable)"
    header = next(line for line in lines if line.startswith("| Row"))
    assert header.split(" | ")[2:4] == ["leader_0 greedy IQM", "leader_0 greedy mean"]
    cells = [line.strip(" |").split(" | ") for line in lines if line.startswith("| MAGA")]
    rows = {c[0]: c[1:] for c in cells}
    flat_cells = ["150.0 [150.0, 150.0]"] * 2 + ["120.0 [120.0, 120.0]"] * 2  # leader: greedy, training
    flat_cells += ["140.0 [140.0, 140.0]"] * 2 + ["130.0 [130.0, 130.0]"] * 2  # follower
    assert rows[title(SIL)] == ["3", *flat_cells]
    # no greedy follower return: n/a; its training return is still there
    partial_cells = ["100.0 [100.0, 100.0]"] * 4 + ["n/a"] * 2 + ["90.0 [90.0, 90.0]"] * 2
    assert rows[title(SIL_SUB)] == ["2", *partial_cells]
    pool = COMPARISONS[0][0]
    assert f"| {pool} | leader_0 | greedy | 1.00 [1.00, 1.00] |" in lines
    assert lines[-1] == "![robust_final_returns.png](robust_final_returns.png)"
    assert section([synthetic(SIL, [1.0, 2.0], [1.0, 2.0], task="task2")], [], tmp_path) == []


def runs_of(labels: tuple[str, ...], root: Path) -> list[Run]:
    rng = np.random.default_rng(0)
    return [
        Run(
            job=Job(overrides=(), job_dir=root, algo=key.split("-")[0], seed=seed, label=key),
            run_id=f"{key}{seed}",
            curves={a: rng.normal(150.0, 5.0, 70) for a in AGENTS},
            success=np.ones(70),
            end_reasons=np.zeros(70),
            wall_s=10.0,
            start_ms=0,
            end_ms=1,
        )
        for key in labels
        for seed in (0, 1)
    ]


def test_figures_per_seed_points_improvements_and_iqm_curves(tmp_path: Path) -> None:
    rows = rows_of_known_answers()
    paths = write_figures(runs_of((SIL, SIL_SUB), tmp_path), rows, LEVELS, tmp_path / "out")
    assert [p.name for p in paths] == [
        "robust_final_returns.png",
        "robust_probability_of_improvement.png",
        "robust_iqm_curve_paper_leader.png",
        "robust_iqm_curve_paper_follower.png",
    ]
    assert all(p.read_bytes()[:8] == PNG for p in paths)
    # one row: nothing to compare, so no probability-of-improvement chart; no Task I row: no figure
    alone = write_figures(runs_of((SIL,), tmp_path), rows[:1], LEVELS, tmp_path / "alone")
    assert "robust_probability_of_improvement.png" not in [p.name for p in alone] and len(alone) == 3
    assert write_figures([], rows[3:], LEVELS, tmp_path / "none") == []
