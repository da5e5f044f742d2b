"""The paper's claims about the faithful method, and what each addition contributes, judged from the rows.

Pure functions of the aggregated rows (and the demonstrations' levels), so each verdict can be tested on
synthetic numbers. A claim is **yes** when every interval it rests on lies on the claimed side of its
threshold, **no** when one lies on the other side, **inconclusive** when an interval straddles it, and
*not judged* when a row it needs is missing, *needs >= 2 seeds* when a row it needs has one seed (no
interval, so no verdict); the text names the numbers that decided it, the rule and the
seeds. The intervals are 95 % intervals of the seed mean (:mod:`magaisil.report.robust`: Student's t by
default, rliable's stratified percentile bootstrap as an option); a contribution is judged by the
probability of improvement. Claims are judged on both the greedy return on the task the runs trained on
(the paper's: Task I) and the training return (stochastic policy, last 50 episodes);
:mod:`magaisil.report.replication` asks each verdict again of two disjoint halves of the seeds. The
additions' contributions: :mod:`magaisil.report.contributions`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from magaisil.envs.core import group_of
from magaisil.report.labels import SIL, SIL_OPT, TASK_LABELS, TASKS, demos_title, row_label, title
from magaisil.report.robust import interval_name
from magaisil.report.rows import Row, Summary, difference, summarize

CLOSE = 0.05  # "as well as": within 5 % of the reference
SHARE = 0.95  # "reaches": at least 95 % of the reference's return
NOT_JUDGED = "not judged"
MIN_SEEDS = 2  # an interval over seeds needs two
NEEDS = f"needs >= {MIN_SEEDS} seeds"  # a row with one seed: its cells and every verdict resting on it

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


def rule_at_level() -> str:
    return (
        f"yes when every 95 % {interval_name()} interval of the seed mean lies within {CLOSE:.0%} of the "
        'level (the paper: it "fluctuated around the sub-optimal demonstrations"), no, below / no, above '
        "when one lies wholly below / above that band, else inconclusive"
    )


def rule_transfer() -> str:
    return (
        f"per task, MAGAISIL's greedy success rate within {CLOSE:.0%} points of MAGAIL-optimal's own and "
        f"each mean return within {CLOSE:.0%} of its own or better: yes; below it with overlapping "
        f"{interval_name()} intervals: inconclusive; else no"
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
    """mean ± half-width; one seed has no interval: its value and :data:`NEEDS`, never "± 0.0"."""
    if s.n == 0 or math.isnan(s.mean):
        return "n/a"
    return f"{s.mean:.1f} ({NEEDS})" if s.n < MIN_SEEDS else f"{s.mean:.1f} ± {s.half:.1f}"


def interval(s: Summary) -> str:
    """mean [low, high], each bound the interval's own rounded (not mean ± a rounded half-width)."""
    if s.n == 0 or math.isnan(s.mean):
        return "n/a"
    return f"{s.mean:.1f} ({NEEDS})" if s.n < MIN_SEEDS else f"{s.mean:.1f} [{s.low:.1f}, {s.high:.1f}]"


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


def at_level(s: Summary, level: float) -> str:
    """ "at the level", two-sided: yes when the interval lies within ±5 % of it; "no, below" / "no, above"
    when it lies wholly below / above that band; inconclusive when it straddles an edge."""
    low, high = level - CLOSE * abs(level), level + CLOSE * abs(level)
    if s.high < low:
        return "no, below"
    if s.low > high:
        return "no, above"
    return "yes" if low <= s.low and s.high <= high else "inconclusive"


def as_well_as(a: Summary, b: Summary, tolerance: float | None = None) -> str:
    """yes: ``a``'s mean is within ``tolerance`` of ``b``'s or better (default 5 % of ``b``'s mean);
    inconclusive: below it with overlapping intervals; else no."""
    tolerance = CLOSE * abs(b.mean) if tolerance is None else tolerance
    if a.mean >= b.mean - tolerance:
        return "yes"
    return "inconclusive" if a.high >= b.low and b.high >= a.low else "no"


def combine(outcomes: Iterable[str]) -> str:
    """yes when every outcome is; no (with each side said: "no, below", "no, below and above") when one
    is no; else inconclusive."""
    outcomes = list(outcomes)
    if outcomes and all(o == "yes" for o in outcomes):
        return "yes"
    nos = [o for o in outcomes if o == "no" or o.startswith("no, ")]
    if not nos:
        return "inconclusive"
    if "no" in nos:
        return "no"
    sides = [side for side in ("below", "above") if f"no, {side}" in nos]
    return f"no, {' and '.join(sides)}"


def when(n: int | None) -> str:
    return "never" if n is None else f"after {n} episode{'s' if n != 1 else ''}"


def row_table(rows: Sequence[Row]) -> dict[tuple[str, str], Row]:
    return {(r.label, r.task): r for r in rows if r.seeds > 0}


def not_judged(
    name: str, table: Mapping[tuple[str, str], Row], needed: Sequence[tuple[str, str]]
) -> Verdict | None:
    """The verdict of a claim that cannot be judged: a row it needs is missing (*not judged*) or has fewer
    than :data:`MIN_SEEDS` seeds (:data:`NEEDS`: one seed has no interval); None when it can be."""
    absent = [f"{title(k)} on {task_label(t)}" for k, t in needed if (k, t) not in table]
    if absent:
        return Verdict(name, NOT_JUDGED, [f"no evaluated run of {' / '.join(absent)}"])
    few = [f"{title(k)} {table[k, t].seeds}" for k, t in needed if table[k, t].seeds < MIN_SEEDS]
    if few:
        return Verdict(name, NEEDS, [f"seeds: {', '.join(few)}: an interval needs {MIN_SEEDS}"])
    return None


def claims(rows: Sequence[Row], levels: Levels, task: str = "task1") -> list[Verdict]:
    """The paper's five claims about the faithful method, in order, for runs
    trained on ``task`` (its rows and its demonstrations' ``levels``; transfer to the other tasks)."""
    t = row_table(rows)
    return [
        *_claims_1_to_3(t, levels, "suboptimal", task),
        _optimal_reaches_demos(t, levels, task),
        _transfers(t, task),
    ]


def expert_claims(rows: Sequence[Row], levels: Levels, demos: str, task: str = "task1") -> list[Verdict]:
    """Claims 1-3 with the demonstrations of another sub-optimal expert (``magaisil-<demos>``,
    ``magail-<demos>`` and MAGAIL-optimal rows; ``levels[demos]``)."""
    return _claims_1_to_3(row_table(rows), levels, demos, task)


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
    if (no := not_judged(name, t, [(sil, task)])) is not None:
        return no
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
    if (no := not_judged(name, t, [(sil, task), (SIL_OPT, task)])) is not None:
        return no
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
        f"Claim 3: MAGAIL from {demos_title(demos)} demos stays at their level (within {CLOSE:.0%}), "
        f"neither below nor above it ({task_label(task)})."
    )
    if (no := not_judged(name, t, [(sub, task)])) is not None:
        return no
    m = t[sub, task]
    parts, outcomes, checks = [], [], []
    for a in m.returns:
        level = levels[demos][group_of(a)]
        greedy = at_level(m.returns[a], level)
        train = at_level(m.final[a], level) if a in m.final else "inconclusive"
        outcomes += [greedy, train]
        checks += _level_checks(m, a, greedy, train, level)
        band = f"{level - CLOSE * abs(level):.1f}-{level + CLOSE * abs(level):.1f}"
        parts.append(
            f"{a}: greedy {interval(m.returns[a])} -> {greedy}, training {_final(m, a)} -> {train}, vs the "
            f"{demos_title(demos)} demos' {level:.1f} (±{CLOSE:.0%}: {band}; "
            f"training mean reaches the level {when(m.first_reached(a, level))})"
        )
    return Verdict(name, combine(outcomes), parts, rule_at_level(), seeds_of(t, (sub, task)), checks)


def _optimal_reaches_demos(t: Mapping[tuple[str, str], Row], levels: Levels, task: str) -> Verdict:
    name = (
        f"Claim 4: MAGAIL from optimal demos reaches >= {SHARE:.0%} of their return with 100% greedy "
        f"success ({task_label(task)})."
    )
    if (no := not_judged(name, t, [(SIL_OPT, task)])) is not None:
        return no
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
        f"Claim 5: MAGAISIL's {task_label(task)} policies transfer to "
        f"{' and '.join(task_label(x) for x in others)} as well as MAGAIL-optimal's: success and return "
        f"per task within {CLOSE:.0%} of its own (overlapping intervals below it: inconclusive)."
    )
    needed = [(k, x) for x in others for k in (SIL, SIL_OPT)]
    if (no := not_judged(name, t, needed)) is not None:
        return no
    parts, outcomes = [], []
    for x in others:
        s, o = t[SIL, x], t[SIL_OPT, x]
        success = success_as_well_as(s, o)
        outcomes.append(success)
        parts.append(f"{task_label(x)} success {_rate(s)} vs {_rate(o)} -> {success}")
        for a in s.returns:
            outcomes.append(as_well_as(s.returns[a], o.returns[a]))
            vs = f"{interval(s.returns[a])} vs {interval(o.returns[a])}"
            parts.append(f"{task_label(x)} {a}: {vs} -> {outcomes[-1]}")
    return Verdict(name, combine(outcomes), parts, rule_transfer(), seeds_of(t, *needed), list(parts))


def success_summary(row: Row) -> Summary:
    """The row's greedy success rate as a summary over its seeds (each seed's share of its episodes);
    a row without per-seed counts: its pooled rate, as one value."""
    if not row.success_by_seed:
        return summarize([row.success_rate])
    seeds = sorted(row.success_by_seed)
    rates = [row.success_by_seed[i][0] / row.success_by_seed[i][1] for i in seeds]
    return summarize(rates, seeds, bounds=(0.0, 1.0))


def success_as_well_as(row: Row, reference: Row) -> str:
    """Claim 5's success rule: ``row``'s rate within :data:`CLOSE` (points) of the reference row's own;
    below it, inconclusive where the per-seed intervals overlap, else no."""
    if math.isnan(row.success_rate) or math.isnan(reference.success_rate):
        return "inconclusive"
    if row.success_rate >= reference.success_rate - CLOSE:
        return "yes"
    a, b = success_summary(row), success_summary(reference)
    if min(a.n, b.n) < MIN_SEEDS:
        return "no"
    return as_well_as(a, b, CLOSE)


def _final(row: Row, agent: str) -> str:
    return interval(row.final[agent]) if agent in row.final else "n/a"


def _rate(row: Row) -> str:
    return "n/a" if math.isnan(row.success_rate) else f"{row.success_rate:.0%} of {row.episodes}"
