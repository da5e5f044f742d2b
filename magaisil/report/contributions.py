"""What each addition contributes, judged from the rows: the probability of improvement of (with over
without) on the per-seed values, with the interval of the difference of means beside it (rliable)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from magaisil.report.labels import BC_ASSIST, BC_WARMSTART, FILTERED_BC, NOISE, SIL, SIL_SUB, title
from magaisil.report.robust import Estimate, probability_of_improvement
from magaisil.report.rows import Row, difference
from magaisil.report.verdicts import Verdict, interval, not_judged, row_table, seeds_of

RULE_POI = (
    "probability of improvement P(a seed with it beats a seed without it), rliable, with its 95 % "
    "stratified-bootstrap interval: helps when the interval lies above 0.5, hurts when below, else no "
    "measurable difference"
)

# (what is measured, the row with it, the row without it): the difference is with - without.
CONTRIBUTIONS = (
    ("BC assist (warm start + refresh after swaps)", BC_ASSIST, SIL),
    ("BC warm start alone", BC_WARMSTART, SIL),
    ("The self-imitation pool (MAGAISIL vs MAGAIL, sub-optimal demos)", SIL, SIL_SUB),
    ("GAIL + PPO over filtered BC", SIL, FILTERED_BC),
    ("Trainer mistakes, epsilon 0.1 (vs the rational trainer)", NOISE[0], SIL),
    ("Trainer mistakes, epsilon 0.25 (vs the rational trainer)", NOISE[1], SIL),
    ("Stochastic trainer (vs the rational trainer)", NOISE[2], SIL),
)


def effect(p: Estimate) -> str:
    """From the interval of a probability of improvement: helps (above 0.5), hurts (below 0.5), else no
    measurable difference."""
    if p.low > 0.5:
        return "helps"
    return "hurts" if p.high < 0.5 else "no measurable difference"


def overall(effects: Iterable[str]) -> str:
    found = set(effects)
    if "helps" in found and "hurts" in found:
        return "mixed (helps one measure, hurts another)"
    return next((e for e in ("helps", "hurts") if e in found), "no measurable difference")


def contributions(
    rows: Sequence[Row], pairs: Sequence[tuple[str, str, str]] = CONTRIBUTIONS, task: str = "task1"
) -> list[Verdict]:
    """Each addition's effect on the training task: the probability of improvement of (with over without)
    on the per-seed values, with the bootstrap interval of the difference of means beside it. ``pairs``:
    (what is measured, the row with it, the row without it)."""
    t = row_table(rows)
    out = []
    for name, with_, without in pairs:
        heading = f"{name}: {title(with_)} minus {title(without)}."
        if (no := not_judged(heading, t, [(with_, task), (without, task)])) is not None:
            out.append(no)
            continue
        w, wo = t[with_, task], t[without, task]
        parts, effects, checks = [], [], []
        for a in w.returns:
            for what, mine, ref in (("greedy", w.returns, wo.returns), ("training", w.final, wo.final)):
                if a in mine and a in ref:
                    d = difference(mine[a], ref[a])
                    p = probability_of_improvement(mine[a].values, ref[a].values)
                    effects.append(effect(p))
                    gain = f"P(improvement) {p.text(2)}, mean difference {interval(d)}"
                    parts.append(f"{a} {what} {gain} -> {effects[-1]}")
                    checks.append(f"{a} {what} P {p.text(2)} -> {effects[-1]}")
        seeds = seeds_of(t, (with_, task), (without, task))
        out.append(Verdict(heading, overall(effects), parts, RULE_POI, seeds, checks))
    return out
