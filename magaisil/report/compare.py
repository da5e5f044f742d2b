"""Two reports' per-seed values side by side: ``python -m magaisil.report.compare A/seeds.csv B/seeds.csv``.

What a question like "does this CPU's kernel path (or this commit, or this machine) change what a row
learns?" needs: the same rows trained twice, each time reported, and for every (row, task, measure, agent)
both have, the two seed means, their difference ``A - B`` with Welch's t interval (unequal seed counts and
spreads; the report's default interval) and its two-sided p-value, and P(a seed of A beats a seed of B) over
every pair of seeds (Mann-Whitney's U / (n_A n_B), ties half). *differ* when the difference's interval
excludes 0, else *no measurable difference*. Keys only one side has are counted, not compared.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from magaisil.report.robust import welch_interval
from magaisil.report.rows import read_seed_table

MEASURES = ("greedy_return", "greedy_success", "training_return")
Key = tuple[str, str, str, str]  # label, task, measure, agent


@dataclass(frozen=True)
class Comparison:
    key: Key
    n_a: int
    n_b: int
    mean_a: float
    mean_b: float
    low: float  # Welch's 95 % interval of mean_a - mean_b
    high: float
    p_value: float  # Welch's two-sided
    p_a_beats_b: float  # over all seed pairs, ties half

    @property
    def verdict(self) -> str:
        return "differ" if self.low > 0 or self.high < 0 else "no measurable difference"

    def line(self) -> str:
        label, task, measure, agent = self.key
        where = " ".join(x for x in (label, task or "(training task)", measure, agent) if x)
        return (
            f"{where}: A {self.mean_a:.1f} ({self.n_a} seeds), B {self.mean_b:.1f} ({self.n_b} seeds); "
            f"A - B {self.mean_a - self.mean_b:+.1f} [{self.low:.1f}, {self.high:.1f}], Welch p "
            f"{self.p_value:.2f}, P(A seed > B seed) {self.p_a_beats_b:.2f}: {self.verdict}"
        )


def pair_probability(a: Sequence[float], b: Sequence[float]) -> float:
    """P(X > Y) + P(X = Y) / 2 over every pair of one value of ``a`` and one of ``b``."""
    x, y = np.asarray(a, dtype=float)[:, None], np.asarray(b, dtype=float)[None, :]
    return float(((x > y) + 0.5 * (x == y)).mean())


def compare_values(key: Key, a: Sequence[float], b: Sequence[float]) -> Comparison:
    """One key's comparison; both sides need two seeds or more (a spread)."""
    if len(a) < 2 or len(b) < 2:
        raise ValueError(f"{key}: need >= 2 seeds on each side, got {len(a)} and {len(b)}")
    low, high = welch_interval(a, b)
    if np.var(a) + np.var(b) == 0:
        p = 1.0 if np.mean(a) == np.mean(b) else 0.0
    else:
        p = float(stats.ttest_ind(a, b, equal_var=False).pvalue)
    return Comparison(
        key, len(a), len(b), float(np.mean(a)), float(np.mean(b)), low, high, p, pair_probability(a, b)
    )


def compare(
    path_a: Path, path_b: Path, measures: Sequence[str] = MEASURES, labels: Sequence[str] = ()
) -> tuple[list[Comparison], list[Key]]:
    """The comparisons of the keys both files hold (optionally of some labels), and the keys only one has."""
    a, b = read_seed_table(path_a), read_seed_table(path_b)
    wanted = [k for k in a.keys() | b.keys() if k[2] in measures and (not labels or k[0] in labels)]
    both = sorted(k for k in wanted if k in a and k in b and len(a[k]) >= 2 and len(b[k]) >= 2)
    lone = sorted(k for k in wanted if k not in both)
    return [compare_values(k, list(a[k].values()), list(b[k].values())) for k in both], lone


def main(argv: Sequence[str] | None = None) -> list[Comparison]:
    parser = argparse.ArgumentParser(
        prog="python -m magaisil.report.compare", description=__doc__.split("\n")[0]
    )
    parser.add_argument("a", type=Path, help="a report's seeds.csv (A)")
    parser.add_argument("b", type=Path, help="another report's seeds.csv (B)")
    parser.add_argument(
        "--measure", action="append", choices=MEASURES, help="compare only this measure (repeatable)"
    )
    parser.add_argument("--label", action="append", default=[], help="compare only this row (repeatable)")
    args = parser.parse_args(argv)
    for path in (args.a, args.b):
        if not path.is_file():
            parser.error(f"{path} is not a file (a report writes seeds.csv beside report.md)")
    try:
        found, lone = compare(args.a, args.b, args.measure or MEASURES, args.label)
    except ValueError as err:
        parser.error(str(err))
    for c in found:
        print(c.line())
    differ = sum(c.verdict == "differ" for c in found)
    print(f"{len(found)} compared, {differ} differ at 95 %; {len(lone)} on one side only (or under 2 seeds)")
    if differ:  # many keys at 95 % each: about 1 in 20 differs where nothing does
        print(f"  by chance alone, where nothing differs: {0.05 * len(found):.1f} of {len(found)} expected")
    return found


if __name__ == "__main__":
    main()
