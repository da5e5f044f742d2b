"""The report's replication protocol (magaisil/report/replication.py) on synthetic seed sets: a verdict is
decided where both halves of the seeds reach it too, fragile where one half does not."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from magaisil.report.labels import SIL, SIL_OPT
from magaisil.report.replication import (
    FRAGILE,
    Split,
    decide,
    load_split,
    replicate,
    split_seeds,
    subset_row,
    table,
)
from magaisil.report.rows import Row, summarize
from magaisil.report.verdicts import claims

AGENTS = ("leader_0", "follower_0")
LEVELS = {"optimal": {"leader": 200.0, "follower": 180.0}, "suboptimal": {"leader": 150.0, "follower": 140.0}}
SEEDS = tuple(range(10))


def row(label: str, leader: list[float], follower: list[float], won: list[int] | None = None) -> Row:
    """A Task I row of seeds 0..n-1: these greedy and training returns, 5 greedy episodes a seed of which
    ``won[k]`` succeed (default all)."""
    seeds = list(range(len(leader)))
    values = dict(zip(AGENTS, (leader, follower)))
    won = [5] * len(seeds) if won is None else won
    by_seed = {s: (w, 5) for s, w in zip(seeds, won)}
    return Row(
        label=label,
        task="task1",
        seeds=len(seeds),
        returns={a: summarize(v, seeds) for a, v in values.items()},
        success_rate=sum(won) / (5 * len(seeds)),
        episodes=5 * len(seeds),
        final={a: summarize(v, seeds) for a, v in values.items()},
        curves={a: np.repeat(np.asarray(v)[:, None], 60, axis=1) for a, v in values.items()},
        seed_ids=tuple(seeds),
        success_by_seed=by_seed,
    )


def judge(rows: list[Row]):
    return claims(rows, LEVELS)


def test_the_halves_of_each_split_are_disjoint_and_cover_the_seeds() -> None:
    assert split_seeds(SEEDS, Split()) == ((0, 1, 2, 3, 4), (5, 6, 7, 8, 9))
    assert split_seeds([9, 3, 1, 7, 5, 11, 13], Split()) == ((1, 3, 5), (7, 9, 11, 13))
    assert split_seeds(SEEDS, Split("parity")) == ((0, 2, 4, 6, 8), (1, 3, 5, 7, 9))
    # held-out seeds named before the run; one the sweep did not run is left out
    assert split_seeds(SEEDS, Split("held_out", (7, 8, 9, 42))) == ((0, 1, 2, 3, 4, 5, 6), (7, 8, 9))


def test_decide_is_the_protocols_rule() -> None:
    assert decide("yes", "yes", "yes") == "yes" and decide("no", "no", "no") == "no"
    assert decide("yes", "yes", "inconclusive") == FRAGILE and decide("no", "yes", "no") == FRAGILE
    assert decide("helps", "helps", "no measurable difference") == FRAGILE
    assert decide("inconclusive", "yes", "yes") == "inconclusive"  # halves cannot decide what all leave open
    assert decide("yes", "not judged", "yes") == "yes (unreplicated)"
    assert decide("yes", "needs >= 2 seeds", "yes") == "yes (unreplicated)"
    assert decide("needs >= 2 seeds", "yes", "yes") == "needs >= 2 seeds"


def test_agreeing_halves_decide_and_disagreeing_halves_are_fragile() -> None:
    """Claim 1 (above 150 / 140): every seed far above: decided yes. Seeds 5-9 near the follower's level:
    the whole set is still above it, half B straddles it, so the yes is fragile, with half B's numbers."""
    leader = [160.0 + k for k in range(10)]
    high = [160.0, 161.0, 162.0, 163.0, 164.0]
    near = [137.0, 139.0, 141.0, 143.0, 145.0]
    agree, disagree = row(SIL, leader, high + high), row(SIL, leader, high + near)
    (one, *_), (two, *_) = replicate(judge, [agree]), replicate(judge, [disagree])
    assert (one.whole.verdict, one.halves[0].verdict, one.halves[1].verdict, one.verdict) == ("yes",) * 4
    assert (two.whole.verdict, two.halves[0].verdict, two.halves[1].verdict) == ("yes", "yes", "inconclusive")
    assert two.verdict == FRAGILE
    text = two.line()
    assert "half A (seeds 0-4): yes; half B (seeds 5-9): inconclusive. Verdict: **fragile**." in text
    # half B's own interval of the follower's mean (141.0 over seeds 5-9) stands beside the whole's
    assert "  - Half B (seeds 5-9): " in text and "follower_0 greedy 141.0 [" in text
    cells = table([two], Split())
    assert cells[2].startswith("| Claim | All seeds | Half A (seeds 0-4) | Half B (seeds 5-9) | Verdict |")
    assert cells[-1].startswith("| Claim 1 | yes: ") and cells[-1].endswith("| **fragile** |")


def test_the_parity_split_can_disagree_where_the_halves_agree() -> None:
    """Twenty seeds, the odd ones near the follower's level: the first and second halves mix them (both
    above it: decided), the parity split puts them all in one half (straddling: fragile)."""
    leader = [160.0 + k for k in range(20)]
    near = iter(138.5 + 0.5 * k for k in range(10))
    follower = [160.0 + k if k % 2 == 0 else next(near) for k in range(20)]
    r = [row(SIL, leader, follower)]
    first = replicate(judge, r, Split())[0]
    parity = replicate(judge, r, Split("parity"))[0]
    assert first.whole.verdict == parity.whole.verdict == "yes"
    assert (first.halves[0].verdict, first.halves[1].verdict, first.verdict) == ("yes", "yes", "yes")
    halves = (parity.halves[0].verdict, parity.halves[1].verdict)
    assert halves == ("yes", "inconclusive") and parity.verdict == FRAGILE


def test_a_half_is_judged_on_its_own_seeds_success() -> None:
    """Claim 4 needs 100 % greedy success: one failing episode among seeds 5-9 makes half B (and the whole)
    no, half A yes; the whole's no is fragile."""
    opt = row(SIL_OPT, [200.0, 201.0, 199.0] * 3 + [200.0], [180.0, 181.0, 179.0] * 3 + [180.0])
    failing = row(SIL_OPT, opt.returns["leader_0"].values, opt.returns["follower_0"].values, [5] * 9 + [4])
    assert subset_row(failing, (0, 1, 2, 3, 4)).success_rate == 1.0
    assert subset_row(failing, (5, 6, 7, 8, 9)).success_rate == pytest.approx(24 / 25)
    ok, bad = replicate(judge, [opt])[3], replicate(judge, [failing])[3]
    assert ok.verdict == "yes"
    assert (bad.whole.verdict, bad.halves[0].verdict, bad.halves[1].verdict, bad.verdict) == (
        "no",
        "yes",
        "no",
        FRAGILE,
    )


def test_subset_row_keeps_only_its_seeds() -> None:
    r = row(SIL, [float(k) for k in range(10)], [float(10 * k) for k in range(10)])
    half = subset_row(r, (1, 3, 5))
    assert half.seeds == 3 and half.seed_ids == (1, 3, 5)
    assert half.returns["follower_0"].values == (10.0, 30.0, 50.0) and half.final["leader_0"].mean == 3.0
    assert half.curves["leader_0"].shape == (3, 60) and half.curves["leader_0"][:, 0].tolist() == [1, 3, 5]


def test_too_few_seeds_are_unreplicated() -> None:
    r = row(SIL, [160.0, 161.0, 162.0], [150.0, 151.0, 152.0])
    found = replicate(judge, [r])
    assert found[0].verdict == "yes (unreplicated)" and found[1].verdict == "not judged"
    assert "a half needs 2 seeds; 1 and 2 here" in found[0].line()


def test_the_split_config_is_validated(tmp_path: Path) -> None:
    """The committed config names the held-out seeds 30-39 and the tuning seed 0, never held out."""
    assert load_split() == Split("halves", tuple(range(30, 40)), (0,))
    path = tmp_path / "replication.yaml"
    path.write_text("how: held_out\nheld_out: [7, 8, 9]\n")
    assert load_split(path) == Split("held_out", (7, 8, 9))
    path.write_text("how: parity\nheld_out: [1]\ntuning_seeds: [2]\n")
    assert load_split(path) == Split("parity", (1,), (2,))
    for text, message in (
        ("how: random\n", "replication.how must be one of halves, parity, held_out, got 'random'"),
        ("how: held_out\n", "replication.held_out: how=held_out needs a list of seeds, got none"),
        ("how: held_out\nheld_out: [1, 1]\n", "replication.held_out: seeds repeat in [1, 1]"),
        ("how: held_out\nheld_out: [a]\n", "held_out must be a list of integer seeds"),
        (
            "held_out: [0, 30]\n",
            "replication.held_out: [0] tuned the settings (tuning_seeds): never held out",
        ),
        ("held_out: [3]\ntuning_seeds: [3]\n", "[3] tuned the settings"),
        ("split: parity\n", "unknown key(s) ['split']; allowed: how, held_out, tuning_seeds"),
    ):
        path.write_text(text)
        with pytest.raises(ValueError, match=re.escape(message)):
            load_split(path)


def test_held_out_seeds_are_judged_apart_and_disagreement_is_said() -> None:
    """Seeds 0-29 main, 30-39 held out (named before the run). Claim 1 (above 150 / 140): all 40 seeds far
    above it agree; held-out followers near the level make the held-out verdict inconclusive while the main
    seeds, their halves and the verdict stay yes, and the report says they disagree. Seed 0 is main."""
    split = Split("halves", tuple(range(30, 40)))
    assert split_seeds(range(40), split) == (tuple(range(15)), tuple(range(15, 30)))
    leader = [160.0 + k % 7 for k in range(40)]
    high = [155.0 + k % 5 for k in range(40)]
    agree = replicate(judge, [row(SIL, leader, high)], split)[0]
    assert (agree.whole.verdict, agree.verdict, agree.held.verdict) == ("yes", "yes", "yes")
    assert agree.held_seeds == tuple(range(30, 40)) and agree.disagreement == ""
    assert agree.whole.seeds.endswith("demos 30") and agree.held.seeds.endswith("demos 10")
    near = high[:30] + [136.0, 138.0, 140.0, 142.0, 144.0, 137.0, 139.0, 141.0, 143.0, 145.0]
    found = replicate(judge, [row(SIL, leader, near)], split)
    one = found[0]
    assert (one.whole.verdict, one.verdict, one.held.verdict) == ("yes", "yes", "inconclusive")
    assert one.disagreement == "held-out seeds 30-39: inconclusive, main seeds: yes"
    text = one.line()
    assert (
        "Main seeds: yes; half A (seeds 0-14): yes; half B (seeds 15-29): yes; held-out seeds 30-39: " in text
    )
    assert "**They disagree**: held-out seeds 30-39: inconclusive, main seeds: yes." in text
    assert "  - Held-out (seeds 30-39): " in text and "follower_0 greedy 140.5 [" in text
    lines = table(found, split)
    assert (
        "| Claim | Main seeds | Half A (seeds 0-14) | Half B (seeds 15-29) | Held-out (seeds 30-39) |"
        in (lines[2])
    )
    assert lines[4].endswith("| **yes** (held-out disagrees: inconclusive) |")
    # a sweep of seeds 0-9 ran none of the held-out seeds: judged on all its seeds, no held-out column
    plain = replicate(judge, [row(SIL, leader[:10], high[:10])], split)[0]
    assert plain.held is None and plain.seeds == ((0, 1, 2, 3, 4), (5, 6, 7, 8, 9))
    assert "Held-out" not in "\n".join(table([plain], split)) and "All seeds: yes" in plain.line()
