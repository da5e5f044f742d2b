"""The paper's claims about the faithful method, and what each addition contributes, judged from the rows.

Pure functions of the aggregated rows (and the demonstrations' levels), so each verdict can be tested on
synthetic numbers. A claim is **yes** when every interval it rests on lies on the claimed side of its
threshold, **no** when one lies on the other side, **inconclusive** when an interval straddles it, and
*not judged* when a row it needs is missing; the text names the numbers that decided it, the rule and the
seeds. The intervals are 95 % intervals of the seed mean (:mod:`magaisil.report.robust`: Student's t by
default, rliable's stratified percentile bootstrap as an option); a contribution is judged by the
probability of improvement. Claims are judged on both the greedy return on the task the runs trained on
(the paper's: Task I) and the training return (stochastic policy, last 50 episodes);
:mod:`magaisil.report.replication` asks each verdict again of two disjoint halves of the seeds.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from magaisil.envs.core import group_of
from magaisil.report.labels import (
    BC_ASSIST,
    BC_WARMSTART,
    FILTERED_BC,
    NOISE,
    SIL,
    SIL_OPT,
    SIL_SUB,
    TASK_LABELS,
    TASKS,
    demos_title,
    row_label,
    title,
)
from magaisil.report.robust import Estimate, interval_name, probability_of_improvement
from magaisil.report.rows import Row, Summary, difference

CLOSE = 0.05  # "as well as": within 5 % of the reference (issue 9, claim 5)
SHARE = 0.95  # "reaches": at least 95 % of the reference's return (issue 9 targets)
NOT_JUDGED = "not judged"

Levels = Mapping[str, Mapping[str, float]]


def rule_level() -> str:
    return (
        f"yes when every 95 % {interval_name()} interval of the seed mean lies on the claimed side of its "
        "threshold, no when one lies wholly on the other side, else inconclusive"
    )


def rule_share() -> str:
    return (
        f"the {interval_name()} interval of mean(MAGAISIL) - {SHARE:.0%} x mean(MAGAIL-optimal): yes at or "
        "above 0, no below 0, inconclusive when it straddles 0"
    )


def rule_transfer() -> str:
    return (
        f"yes when every greedy episode succeeds and each mean is within {CLOSE:.0%} of MAGAIL-optimal's; "
        f"below it with overlapping {interval_name()} intervals: inconclusive"
    )


RULE_POI = (
    "probability of improvement P(a seed with it beats a seed without it), rliable, with its 95 % "
    "stratified-bootstrap interval: helps when the interval lies above 0.5, hurts when below, else no "
    "measurable difference"
)


@dataclass
class Verdict:
    """One claim (or contribution) with its outcome, the numbers that decided it, the rule and the seeds."""

    title: str
    verdict: str
    evidence: list[str]
    rule: str = ""
    seeds: str = ""
    # The decisive numbers in short ("follower_0 training 143.0 [140.1, 146.0] -> yes"): the claims table's
    # cells, one per interval the verdict rests on, so a half's numbers stand beside the whole's.
    checks: list[str] = field(default_factory=list)

    def line(self) -> str:
        how = f" Rule: {self.rule}; {self.seeds}." if self.rule else ""
        return f"- **{self.title}** {'; '.join(self.evidence)}.{how} Verdict: **{self.verdict}**."


def task_label(task: str) -> str:
    return TASK_LABELS.get(task, task)


def seeds_of(t: Mapping[tuple[str, str], Row], *keys: tuple[str, str]) -> str:
    return "seeds: " + ", ".join(f"{title(k)} {t[k, task].seeds}" for k, task in keys if (k, task) in t)


def fmt(s: Summary) -> str:
    return "n/a" if s.n == 0 or math.isnan(s.mean) else f"{s.mean:.1f} ± {s.half:.1f}"


def interval(s: Summary) -> str:
    return f"{s.mean:.1f} [{s.low:.1f}, {s.high:.1f}]"


def above(s: Summary, threshold: float) -> str:
    """yes: the whole interval lies above the threshold; no: none of it does; inconclusive: it straddles."""
    if s.low > threshold:
        return "yes"
    return "no" if s.high <= threshold else "inconclusive"


def at_least(s: Summary, threshold: float) -> str:
    """yes: the whole interval is at or above the threshold; no: it lies below; inconclusive: it straddles."""
    if s.low >= threshold:
        return "yes"
    return "no" if s.high < threshold else "inconclusive"


def not_above(s: Summary, level: float) -> str:
    """ "stays at the level": no when the interval lies above it; yes when it reaches at most 5 % above it."""
    if s.low > level:
        return "no"
    return "yes" if s.high <= level + CLOSE * abs(level) else "inconclusive"


def as_well_as(a: Summary, b: Summary) -> str:
    """yes: ``a``'s mean is within 5 % of ``b``'s or better; inconclusive: below it, intervals overlapping."""
    if a.mean >= b.mean - CLOSE * abs(b.mean):
        return "yes"
    return "inconclusive" if a.high >= b.low and b.high >= a.low else "no"


def combine(outcomes: Iterable[str]) -> str:
    outcomes = list(outcomes)
    if outcomes and all(o == "yes" for o in outcomes):
        return "yes"
    return "no" if "no" in outcomes else "inconclusive"


def when(n: int | None) -> str:
    return "never" if n is None else f"after {n} episode{'s' if n != 1 else ''}"


def _table(rows: Sequence[Row]) -> dict[tuple[str, str], Row]:
    return {(r.label, r.task): r for r in rows if r.seeds > 0}


def _not_judged(
    name: str, table: Mapping[tuple[str, str], Row], needed: Sequence[tuple[str, str]]
) -> Verdict:
    absent = [f"{title(k)} on {task_label(t)}" for k, t in needed if (k, t) not in table]
    return Verdict(name, NOT_JUDGED, [f"no evaluated run of {' / '.join(absent)}"])


def claims(rows: Sequence[Row], levels: Levels, task: str = "task1") -> list[Verdict]:
    """The paper's five claims about the faithful method (issue 9, point 1 targets), in order, for runs
    trained on ``task`` (its rows and its demonstrations' ``levels``; transfer to the other tasks)."""
    t = _table(rows)
    return [
        *_claims_1_to_3(t, levels, "suboptimal", task),
        _optimal_reaches_demos(t, levels, task),
        _transfers(t, task),
    ]


def expert_claims(rows: Sequence[Row], levels: Levels, demos: str, task: str = "task1") -> list[Verdict]:
    """Claims 1-3 with the demonstrations of another sub-optimal expert (``magaisil-<demos>``,
    ``magail-<demos>`` and MAGAIL-optimal rows; ``levels[demos]``): issue 14, point 5."""
    return _claims_1_to_3(_table(rows), levels, demos, task)


def _claims_1_to_3(t: Mapping[tuple[str, str], Row], levels: Levels, demos: str, task: str) -> list[Verdict]:
    return [
        _surpasses_demos(t, levels, demos, task),
        _reaches_optimal(t, demos, task),
        _stays_suboptimal(t, levels, demos, task),
    ]


def _check(agent: str, what: str, s: Summary, outcome: str) -> str:
    return f"{agent} {what} {interval(s)} -> {outcome}"


def _surpasses_demos(t: Mapping[tuple[str, str], Row], levels: Levels, demos: str, task: str) -> Verdict:
    sil = row_label("magaisil", demos)
    name = f"Claim 1: MAGAISIL from {demos_title(demos)} demos surpasses them ({task_label(task)})."
    if (sil, task) not in t:
        return _not_judged(name, t, [(sil, task)])
    s = t[sil, task]
    parts, outcomes, checks = [], [], []
    for a in s.returns:
        level = levels[demos][group_of(a)]
        greedy, train = (
            above(s.returns[a], level),
            above(s.final[a], level) if a in s.final else "inconclusive",
        )
        outcomes += [greedy, train]
        checks += _level_checks(s, a, greedy, train, level)
        parts.append(
            f"{a}: greedy {interval(s.returns[a])} -> {greedy}, training {_final(s, a)} -> {train}, vs the "
            f"{demos_title(demos)} demos' {level:.1f} (training mean reaches it "
            f"{when(s.first_reached(a, level))})"
        )
    return Verdict(name, combine(outcomes), parts, rule_level(), seeds_of(t, (sil, task)), checks)


def _level_checks(row: Row, agent: str, greedy: str, train: str, level: float) -> list[str]:
    out = [f"{_check(agent, 'greedy', row.returns[agent], greedy)} (vs {level:.1f})"]
    if agent in row.final:
        out.append(f"{_check(agent, 'training', row.final[agent], train)} (vs {level:.1f})")
    return out


def _reaches_optimal(t: Mapping[tuple[str, str], Row], demos: str, task: str) -> Verdict:
    sil = row_label("magaisil", demos)
    name = (
        f"Claim 2: MAGAISIL from {demos_title(demos)} demos reaches >= {SHARE:.0%} of MAGAIL-optimal's "
        "return."
    )
    if (sil, task) not in t or (SIL_OPT, task) not in t:
        return _not_judged(name, t, [(sil, task), (SIL_OPT, task)])
    s, o = t[sil, task], t[SIL_OPT, task]
    parts, outcomes, checks = [], [], []
    for a in s.returns:
        for what, mine, ref in (("greedy", s.returns, o.returns), ("training", s.final, o.final)):
            if a not in mine or a not in ref:
                outcomes.append("inconclusive")
                continue
            d = difference(mine[a], ref[a], SHARE)
            outcomes.append(at_least(d, 0.0))
            checks.append(f"{a} {what} - {SHARE:.0%} opt. {interval(d)} -> {outcomes[-1]}")
            parts.append(f"{a} {what}: {fmt(mine[a])} minus {SHARE:.0%} of {fmt(ref[a])} = {interval(d)}")
            parts[-1] += f" -> {outcomes[-1]}"
        if a in o.final:
            target = SHARE * o.final[a].mean
            parts.append(f"{a} training mean reaches {target:.1f} {when(s.first_reached(a, target))}")
    seeds = seeds_of(t, (sil, task), (SIL_OPT, task))
    return Verdict(name, combine(outcomes), parts, rule_share(), seeds, checks)


def _stays_suboptimal(t: Mapping[tuple[str, str], Row], levels: Levels, demos: str, task: str) -> Verdict:
    sub = row_label("magail", demos)
    name = (
        f"Claim 3: MAGAIL from {demos_title(demos)} demos stays at their level, not above it "
        f"({task_label(task)})."
    )
    if (sub, task) not in t:
        return _not_judged(name, t, [(sub, task)])
    m = t[sub, task]
    parts, outcomes, checks = [], [], []
    for a in m.returns:
        level = levels[demos][group_of(a)]
        greedy = not_above(m.returns[a], level)
        train = not_above(m.final[a], level) if a in m.final else "inconclusive"
        outcomes += [greedy, train]
        checks += _level_checks(m, a, greedy, train, level)
        parts.append(
            f"{a}: greedy {interval(m.returns[a])} -> {greedy}, training {_final(m, a)} -> {train}, vs the "
            f"{demos_title(demos)} demos' {level:.1f} (+{CLOSE:.0%}: {level + CLOSE * abs(level):.1f}; "
            f"training mean reaches the level {when(m.first_reached(a, level))})"
        )
    return Verdict(name, combine(outcomes), parts, rule_level(), seeds_of(t, (sub, task)), checks)


def _optimal_reaches_demos(t: Mapping[tuple[str, str], Row], levels: Levels, task: str) -> Verdict:
    name = (
        f"Claim 4: MAGAIL from optimal demos reaches >= {SHARE:.0%} of their return with 100% greedy "
        f"success ({task_label(task)})."
    )
    if (SIL_OPT, task) not in t:
        return _not_judged(name, t, [(SIL_OPT, task)])
    o = t[SIL_OPT, task]
    parts, outcomes, checks = [], [], []
    for a in o.returns:
        target = SHARE * levels["optimal"][group_of(a)]
        greedy = at_least(o.returns[a], target)
        train = at_least(o.final[a], target) if a in o.final else "inconclusive"
        outcomes += [greedy, train]
        checks += _level_checks(o, a, greedy, train, target)
        parts.append(
            f"{a}: greedy {interval(o.returns[a])} -> {greedy}, training {_final(o, a)} -> {train}, vs "
            f"{SHARE:.0%} of the optimal demos' = {target:.1f} (training mean reaches it "
            f"{when(o.first_reached(a, target))})"
        )
    success = "inconclusive" if math.isnan(o.success_rate) else ("yes" if o.success_rate >= 1.0 else "no")
    outcomes.append(success)
    checks.append(f"greedy success {_rate(o)} -> {success}")
    parts.append(f"greedy success {_rate(o)} -> {success}")
    return Verdict(name, combine(outcomes), parts, rule_level(), seeds_of(t, (SIL_OPT, task)), checks)


def _transfers(t: Mapping[tuple[str, str], Row], task: str) -> Verdict:
    others = [x for x in TASKS if x != task]
    name = (
        f"Claim 5: MAGAISIL's {task_label(task)} policies succeed on "
        f"{' and '.join(task_label(x) for x in others)} and score as well as "
        f"MAGAIL-optimal's (within {CLOSE:.0%}; overlapping intervals below it: inconclusive)."
    )
    needed = [(k, x) for x in others for k in (SIL, SIL_OPT)]
    if any(n not in t for n in needed):
        return _not_judged(name, t, needed)
    parts, outcomes = [], []
    for x in others:
        s, o = t[SIL, x], t[SIL_OPT, x]
        success = "inconclusive" if math.isnan(s.success_rate) else ("yes" if s.success_rate >= 1 else "no")
        outcomes.append(success)
        parts.append(f"{task_label(x)} success {_rate(s)} -> {success}")
        for a in s.returns:
            outcomes.append(as_well_as(s.returns[a], o.returns[a]))
            vs = f"{interval(s.returns[a])} vs {interval(o.returns[a])}"
            parts.append(f"{task_label(x)} {a}: {vs} -> {outcomes[-1]}")
    return Verdict(name, combine(outcomes), parts, rule_transfer(), seeds_of(t, *needed), list(parts))


def _final(row: Row, agent: str) -> str:
    return interval(row.final[agent]) if agent in row.final else "n/a"


def _rate(row: Row) -> str:
    return "n/a" if math.isnan(row.success_rate) else f"{row.success_rate:.0%} of {row.episodes}"


# ----------------------------------------------------------------------------------------- contributions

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
    t = _table(rows)
    out = []
    for name, with_, without in pairs:
        heading = f"{name}: {title(with_)} minus {title(without)}."
        if (with_, task) not in t or (without, task) not in t:
            out.append(_not_judged(heading, t, [(with_, task), (without, task)]))
            continue
        w, wo = t[with_, task], t[without, task]
        if min(w.seeds, wo.seeds) < 2:
            out.append(
                Verdict(heading, NOT_JUDGED, [f"seeds {w.seeds} and {wo.seeds}: an interval needs 2 each"])
            )
            continue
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
