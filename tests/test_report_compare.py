"""magaisil.report.compare: two reports' seeds.csv, row by row (the AVX2-vs-default question as a
command): Welch's interval and p-value as scipy computes them, the pair probability counted by hand."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from scipy import stats

from magaisil.report.compare import compare, main, pair_probability
from magaisil.report.rows import SEED_COLUMNS

# follower training returns of faithful MAGAISIL-sub, seeds 0-9, AVX2 and capability default.
AVX2 = [139.0, 138.0, 137.0, 133.0, 130.0, 136.0, 136.0, 147.0, 141.0, 152.0]
DEFAULT = [146.0, 139.0, 136.0, 143.0, 145.0, 152.0, 141.0, 136.0, 146.0, 142.0]
ROW = "magaisil-suboptimal"


def seeds_csv(path: Path, follower: list[float], extra: bool = False) -> Path:
    with path.open("w", newline="") as f:
        out = csv.writer(f)
        out.writerow(SEED_COLUMNS)
        for seed, value in enumerate(follower):
            out.writerow((ROW, "", "training_return", "follower_0", seed, repr(value)))
            out.writerow((ROW, "task1", "greedy_success", "", seed, "1.0"))
        if extra:
            out.writerow(("filtered_bc-suboptimal", "", "training_return", "follower_0", 0, "160.0"))
    return path


def test_the_difference_is_welchs_and_the_pair_probability_counts_pairs(tmp_path: Path) -> None:
    a = seeds_csv(tmp_path / "a.csv", AVX2, extra=True)
    b = seeds_csv(tmp_path / "b.csv", DEFAULT)
    found, lone = compare(a, b)
    assert lone == [("filtered_bc-suboptimal", "", "training_return", "follower_0")]
    by_measure = {c.key[2]: c for c in found}
    success, train = by_measure["greedy_success"], by_measure["training_return"]
    assert (success.low, success.high, success.p_value, success.p_a_beats_b) == (0.0, 0.0, 1.0, 0.5)
    assert success.verdict == "no measurable difference"
    welch = stats.ttest_ind(AVX2, DEFAULT, equal_var=False)
    ci = welch.confidence_interval(0.95)
    assert (train.low, train.high) == pytest.approx((ci.low, ci.high), rel=1e-9)
    assert train.p_value == pytest.approx(welch.pvalue, rel=1e-9)
    wins = sum((x > y) + 0.5 * (x == y) for x in AVX2 for y in DEFAULT)
    assert train.p_a_beats_b == pair_probability(AVX2, DEFAULT) == wins / 100
    assert (train.n_a, train.n_b, train.mean_a, train.mean_b) == (10, 10, 138.9, 142.6)
    assert train.verdict == ("differ" if train.high < 0 or train.low > 0 else "no measurable difference")


def test_the_command_prints_a_line_per_key_and_refuses_a_missing_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a = seeds_csv(tmp_path / "a.csv", AVX2)
    b = seeds_csv(tmp_path / "b.csv", [v + 20 for v in AVX2])  # B clearly above
    (found,) = main([str(a), str(b), "--measure", "training_return", "--label", ROW])
    text = capsys.readouterr().out
    assert (
        f"{ROW} (training task) training_return follower_0: A 138.9 (10 seeds), B 158.9 (10 seeds); " in text
    )
    assert "A - B -20.0 [" in text and text.count(": differ") == 1
    assert "1 compared, 1 differ at 95 %" in text and found.p_a_beats_b == 0.01  # 152 > 150
    with pytest.raises(SystemExit):
        main([str(a), str(tmp_path / "missing.csv")])
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(SystemExit):
        main([str(a), str(tmp_path / "bad.csv")])
