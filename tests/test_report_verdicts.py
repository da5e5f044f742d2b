"""The claims judged on the training task's rows and levels, and the claims' and
contributions' rules on synthetic rows (magaisil.report.verdicts)."""

from __future__ import annotations

import numpy as np
import pytest
from report_fixtures import GOOD_OPT, LEVELS, synthetic

from magaisil.report import Verdict, contributions
from magaisil.report.labels import BC_ASSIST, FILTERED_BC, NOISE, SIL, SIL_OPT, SIL_SUB
from magaisil.report.rows import Row, Scope, scope_levels, summarize
from magaisil.report.runs import demo_levels
from magaisil.report.verdicts import claims

AGENTS = ("leader_0", "follower_0")


def row(label: str, values: tuple[list[float], list[float]], task: str) -> Row:
    seeds = list(range(len(values[0])))
    by_agent = dict(zip(AGENTS, values))
    return Row(
        label=label,
        task=task,
        seeds=len(seeds),
        returns={a: summarize(v, seeds) for a, v in by_agent.items()},
        success_rate=1.0,
        episodes=len(seeds),
        final={a: summarize(v, seeds) for a, v in by_agent.items()},
        curves={a: np.repeat(np.asarray(v)[:, None], 60, axis=1) for a, v in by_agent.items()},
        seed_ids=tuple(seeds),
    )


def test_claims_read_the_training_tasks_rows_and_levels() -> None:
    """160 / 150 lies above Task I's sub-optimal demos (148.7 / 135.4) but below Task III's (176.5 / 158.0):
    a Task III sweep's claim 1 is judged on its Task III rows against Task III's demos, and says so."""
    task1, task3 = demo_levels("task1"), scope_levels(Scope("task3"))
    assert task3["suboptimal"]["follower"] > 150.0 > task1["suboptimal"]["follower"]
    sil = ([160.0, 161.0, 159.0], [150.0, 151.0, 149.0])
    rows = [row(SIL, sil, "task3"), row(SIL, ([100.0] * 3, [100.0] * 3), "task1")]
    one = claims(rows, task3, "task3")[0]
    assert one.verdict == "no" and one.title.endswith("surpasses them (Task III).")
    assert f"vs the sub-optimal demos' {task3['suboptimal']['follower']:.1f}" in one.line()
    # Task I's judgement of the same sweep reads the Task I rows (the greedy test on Task I), not Task III's
    assert claims(rows, task1, "task1")[0].verdict == "no" and "greedy 100.0" in claims(rows, task1)[0].line()
    transfer = claims([*rows, row(SIL_OPT, sil, "task1"), row(SIL_OPT, sil, "task2")], task3, "task3")[4]
    assert transfer.title.startswith("Claim 5: MAGAISIL's Task III policies transfer to Task I and Task II")
    assert "no evaluated run of MAGAISIL, sub-optimal demos on Task II" in transfer.line()


# --------------------------------------------------------------- the claims' rules on synthetic rows


def verdict_of(rows: list[Row], number: int) -> Verdict:
    return claims(rows, LEVELS)[number - 1]


@pytest.mark.usefixtures("percentile_intervals")
def test_claim_1_surpassing_the_suboptimal_demos() -> None:
    """Every interval above 150 / 140: yes; one below: no; one straddling the level: inconclusive."""
    above = synthetic(SIL, [160.0, 161.0, 162.0], [150.0, 151.0, 152.0])
    v = verdict_of([above], 1)
    assert v.verdict == "yes" and "leader_0: greedy 161.0 [160.0, 162.0] -> yes" in v.line()
    assert "Rule: yes when every 95 % stratified-bootstrap interval" in v.line() and "demos 3." in v.line()
    assert "vs the sub-optimal demos' 150.0 (training mean reaches it after 1 episode)" in v.line()
    late = synthetic(SIL, [160.0, 161.0, 162.0], [150.0, 151.0, 152.0])
    late.curves = {a: np.tile(np.arange(100.0) * 2, (3, 1)) for a in AGENTS}
    # 50-episode mean of 0, 2, 4, ...: 2 (k - 1) - 49 past episode 50, first >= 150 at k = 101 (never here).
    assert "reaches it never" in verdict_of([late], 1).line()
    below = synthetic(SIL, [120.0, 121.0, 122.0], [150.0, 151.0, 152.0])
    assert verdict_of([below], 1).verdict == "no"
    # A greedy policy above the level does not make the claim when the training return stays below it.
    train_below = synthetic(
        SIL, [160.0, 161.0, 162.0], [150.0, 151.0, 152.0], train=([120.0] * 3, [150.0] * 3)
    )
    v = verdict_of([train_below], 1)
    assert v.verdict == "no" and "training 120.0 [120.0, 120.0] -> no" in v.line()
    straddles = synthetic(SIL, [140.0, 160.0, 150.0], [150.0, 151.0, 152.0])
    assert verdict_of([straddles], 1).verdict == "inconclusive"
    v = verdict_of([synthetic(SIL_OPT, *GOOD_OPT)], 1)
    assert v.verdict == "not judged" and "MAGAISIL, sub-optimal demos on Task I" in v.line()


@pytest.mark.usefixtures("percentile_intervals")
def test_claim_2_reaching_95_percent_of_magail_optimal() -> None:
    """95 % of 200 / 180 is 190 / 171: the bootstrap interval of (MAGAISIL - 0.95 MAGAIL-opt) against 0."""
    opt = synthetic(SIL_OPT, *GOOD_OPT)
    close = synthetic(SIL, [195.0, 196.0, 194.0], [176.0, 175.0, 177.0])
    v = verdict_of([close, opt], 2)
    assert v.verdict == "yes" and "leader_0 greedy: 195.0 ± 1.0 minus 95% of 200.0 ± 1.0 = 5.0" in v.line()
    assert verdict_of([synthetic(SIL, [160.0, 161.0, 159.0], [176.0, 175.0, 177.0]), opt], 2).verdict == "no"
    wide = synthetic(SIL, [180.0, 200.0, 190.0], [176.0, 175.0, 177.0])
    assert verdict_of([wide, opt], 2).verdict == "inconclusive"
    assert verdict_of([close], 2).verdict == "not judged"


@pytest.mark.usefixtures("percentile_intervals")
def test_claim_3_magail_suboptimal_stays_at_their_level_two_sided() -> None:
    """Within ±5 % of 150 / 140 (142.5-157.5 / 133-147): yes; wholly above the band: no, above; wholly below
    it (the committed 1500-episode row: 131.2 [123.3, 139.0] against 148.7): no, below; across an edge:
    inconclusive."""
    at = synthetic(SIL_SUB, [148.0, 150.0, 152.0], [138.0, 140.0, 142.0])
    v = verdict_of([at], 3)
    assert v.verdict == "yes" and "(±5%: 142.5-157.5;" in v.line() and "neither below nor above" in v.title
    above = synthetic(SIL_SUB, [170.0, 171.0, 172.0], [138.0, 140.0, 142.0])
    v = verdict_of([above], 3)
    assert v.verdict == "no, above" and "leader_0: greedy 171.0 [170.0, 172.0] -> no, above" in v.line()
    below = synthetic(SIL_SUB, [130.0, 131.0, 132.0], [138.0, 140.0, 142.0])
    assert verdict_of([below], 3).verdict == "no, below"
    # between the level and 5 % below it is "at the level" (the old one-sided rule said yes below it too)
    assert verdict_of([synthetic(SIL_SUB, [143.0, 144.0, 145.0], [134.0, 135.0, 136.0])], 3).verdict == "yes"
    both = synthetic(SIL_SUB, [170.0, 171.0, 172.0], [120.0, 121.0, 122.0])
    assert verdict_of([both], 3).verdict == "no, below and above"
    wide = synthetic(SIL_SUB, [140.0, 160.0, 150.0], [138.0, 140.0, 142.0])
    assert verdict_of([wide], 3).verdict == "inconclusive"
    low_edge = synthetic(SIL_SUB, [138.0, 146.0, 142.0], [138.0, 140.0, 142.0])  # straddles 142.5
    assert verdict_of([low_edge], 3).verdict == "inconclusive"
    assert verdict_of([], 3).verdict == "not judged"


@pytest.mark.usefixtures("percentile_intervals")
def test_claim_4_magail_optimal_reaches_the_optimal_demos() -> None:
    """>= 95 % of 200 / 180 for both agents and 100 % greedy success."""
    v = verdict_of([synthetic(SIL_OPT, *GOOD_OPT)], 4)
    assert v.verdict == "yes" and "greedy success 100% of 3 -> yes" in v.line()
    v = verdict_of([synthetic(SIL_OPT, *GOOD_OPT, success=2 / 3)], 4)
    assert v.verdict == "no" and "greedy success 67% of 3 -> no" in v.line()
    assert verdict_of([synthetic(SIL_OPT, [150.0, 151.0, 152.0], GOOD_OPT[1])], 4).verdict == "no"
    straddles = synthetic(SIL_OPT, [180.0, 200.0, 190.0], GOOD_OPT[1])
    assert verdict_of([straddles], 4).verdict == "inconclusive"


@pytest.mark.usefixtures("percentile_intervals")
def test_claim_5_transfer_to_tasks_2_and_3() -> None:
    """Success on both tasks, and each agent within 5 % of MAGAIL-optimal's return there."""

    def rows(sil: tuple[list[float], list[float]], success: float = 1.0, ref: float = 1.0) -> list[Row]:
        out = []
        for task in ("task2", "task3"):
            out += [
                synthetic(SIL, *sil, task=task, success=success),
                synthetic(SIL_OPT, *GOOD_OPT, task=task, success=ref),
            ]
        return out

    v = verdict_of(rows(([192.0, 193.0, 194.0], [178.0, 179.0, 180.0])), 5)
    assert v.verdict == "yes" and "Task II success 100% of 3 vs 100% of 3 -> yes" in v.line()
    assert verdict_of(rows(GOOD_OPT, success=0.5), 5).verdict == "no"
    assert verdict_of(rows(([150.0, 151.0, 152.0], GOOD_OPT[1])), 5).verdict == "no"  # disjoint, 25 % below
    wide = ([150.0, 200.0, 175.0], GOOD_OPT[1])  # 12.5 % below with an interval reaching 200
    assert verdict_of(rows(wide), 5).verdict == "inconclusive"
    v = verdict_of(rows(GOOD_OPT)[:3], 5)
    assert v.verdict == "not judged" and v.evidence == [
        "no evaluated run of MAGAIL, optimal demos on Task III"
    ]


@pytest.mark.usefixtures("percentile_intervals")
def test_contributions_help_hurt_or_make_no_difference() -> None:
    """The probability of improvement of (with over without) per agent and measure decides each effect."""
    base = synthetic(SIL, [160.0, 162.0, 164.0], [150.0, 152.0, 154.0])
    better = synthetic(BC_ASSIST, [190.0, 192.0, 194.0], [170.0, 172.0, 174.0])
    worse = synthetic(NOISE[1], [120.0, 122.0, 124.0], [110.0, 112.0, 114.0])
    same = synthetic(NOISE[0], [150.0, 175.0, 162.0], [140.0, 165.0, 152.0])
    mixed = synthetic(NOISE[2], [190.0, 192.0, 194.0], [120.0, 122.0, 124.0])
    single = synthetic(FILTERED_BC, [100.0], [100.0])
    found = {v.title.split(":")[0]: v for v in contributions([base, better, worse, same, mixed, single])}
    assert found["BC assist (warm start + refresh after swaps)"].verdict == "helps"
    line = found["BC assist (warm start + refresh after swaps)"].line()
    assert "leader_0 greedy P(improvement) 1.00 [1.00, 1.00], mean difference 30.0 [" in line
    assert "Rule: probability of improvement" in line
    assert found["Trainer mistakes, epsilon 0.25 (vs the rational trainer)"].verdict == "hurts"
    assert (
        found["Trainer mistakes, epsilon 0.1 (vs the rational trainer)"].verdict == "no measurable difference"
    )
    assert found["Stochastic trainer (vs the rational trainer)"].verdict.startswith("mixed")
    assert found["BC warm start alone"].verdict == "not judged"  # the row may be absent
    assert "MAGAISIL + BC warm start on Task I" in found["BC warm start alone"].line()
    gail = found["GAIL + PPO over filtered BC"]
    assert (
        gail.verdict == "needs >= 2 seeds"
        and "Filtered BC (accepted pool) 1: an interval needs 2" in gail.line()
    )


def seeded(label: str, task: str, won: list[int], of: int = 1) -> Row:
    """A row of len(won) seeds at GOOD_OPT-like returns whose seed k won ``won[k]`` of ``of`` episodes."""
    n = len(won)
    r = synthetic(label, [200.0 + k % 3 for k in range(n)], [180.0 + k % 3 for k in range(n)], task=task)
    r.success_by_seed = {k: (w, of) for k, w in enumerate(won)}
    r.success_rate, r.episodes = sum(won) / (of * n), of * n
    return r


def test_claim_5_compares_success_with_the_reference_rows_own() -> None:
    """The committed 30-seed Task II: MAGAISIL 97 % (29 of 30 seeds) against MAGAIL-optimal's own 87 %
    (26 of 30): as well as it, yes (the old rule held it to a fixed 100 % and said no). Far below the
    reference with disjoint per-seed intervals: no; below it with overlapping ones: inconclusive."""
    ok = [1] * 29 + [0]

    def judged(sil2: list[int], opt2: list[int]) -> Verdict:
        rows = [seeded(SIL, "task2", sil2), seeded(SIL_OPT, "task2", opt2)]
        rows += [seeded(SIL, "task3", [1] * 30), seeded(SIL_OPT, "task3", [1] * 30)]
        return verdict_of(rows, 5)

    v = judged(ok, [1] * 26 + [0] * 4)
    assert v.verdict == "yes" and "Task II success 97% of 30 vs 87% of 30 -> yes" in v.line()
    assert "within 5% points of MAGAIL-optimal's own" in v.line()
    assert judged([1] * 5 + [0] * 25, [1] * 30).verdict == "no"  # 17 % against 100 %
    assert judged([1] * 25 + [0] * 5, [1] * 28 + [0] * 2).verdict == "inconclusive"  # 83 % against 93 %
    assert judged([1] * 26 + [0] * 4, [1] * 30).verdict == "no"  # 87 % [74, 99.6] below a flat 100 %
    # two-seed rows of one episode each: 0 % against 100 % is no, not a 0.0 +- 0.0 interval
    assert judged([0, 0], [1, 1]).verdict == "no"


def test_one_seed_rows_get_no_interval_and_no_verdict() -> None:
    """A row of one seed shows its value with "needs >= 2 seeds" instead of an interval
    (never "x ± 0.0" or "[x, x]"), and every claim resting on it says "needs >= 2 seeds"."""
    from magaisil.report.markdown import results_table
    from magaisil.report.replication import replicate
    from magaisil.report.verdicts import fmt, interval

    one = [
        synthetic(label, [20.2], [10.1], task=task)
        for label in (SIL, SIL_SUB, SIL_OPT)
        for task in ("task1", "task2", "task3")
    ]
    assert fmt(one[0].returns["leader_0"]) == "20.2 (needs >= 2 seeds)"
    assert interval(one[0].final["follower_0"]) == "10.1 (needs >= 2 seeds)"
    table = "\n".join(results_table(one, LEVELS))
    assert "20.2 (needs >= 2 seeds)" in table and "±" not in table
    found = replicate(lambda r: claims(r, LEVELS), one)
    assert [f.verdict for f in found] == ["needs >= 2 seeds"] * 5
    text = "\n".join(line for f in found for line in (f.line(), *f.cells()))
    for bad in ("± 0.0", "[20.2, 20.2]", "unreplicated", "**yes", "**no"):
        assert bad not in text, bad
    assert "seeds: MAGAISIL, sub-optimal demos 1: an interval needs 2" in found[0].line()


@pytest.mark.usefixtures("percentile_intervals")
def test_claims_1_to_3_with_another_sub_optimal_expert() -> None:
    """The same rules with the rows and the level of the safe expert's demonstrations."""
    from magaisil.report.experts import experts_in
    from magaisil.report.verdicts import expert_claims

    levels = {**LEVELS, "suboptimal_safe": {"leader": 160.0, "follower": 150.0}}
    rows = [
        synthetic("magaisil-suboptimal_safe", [170.0, 171.0, 172.0], [155.0, 156.0, 157.0]),
        synthetic("magail-suboptimal_safe", [158.0, 160.0, 162.0], [148.0, 150.0, 152.0]),
        synthetic(SIL_OPT, *GOOD_OPT),
        synthetic(SIL, [155.0, 156.0, 157.0], [145.0, 146.0, 147.0]),  # the other expert's row is not read
    ]
    one, two, three = expert_claims(rows, levels, "suboptimal_safe")
    assert one.title.startswith("Claim 1: MAGAISIL from safe sub-optimal demos") and one.verdict == "yes"
    assert "vs the safe sub-optimal demos' 160.0" in one.line()
    assert two.verdict == "no"  # 171 < 0.95 x 200
    assert three.verdict == "yes" and "MAGAIL, safe sub-optimal demos 3" in three.line()
    assert expert_claims(rows[1:], levels, "suboptimal_safe")[0].verdict == "not judged"
    # The section appears only when the sweep has rows of two sub-optimal experts.
    assert experts_in([r.label for r in rows]) == ["suboptimal", "suboptimal_safe"]
    assert experts_in([SIL, SIL_SUB, SIL_OPT]) == []
