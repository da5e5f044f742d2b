"""The workload study's report pieces (magaisil/report/workload.py, workload_figure.py) on synthetic runs:
rows by budget and selector, claim 1 per row, the three sentences, the figure and a person-judged row's
measured minutes; the learned judge's rows, their agreement columns read from judge/learned_*,
both curves and a point per row in the figure's lower panels, the sentences with and without it."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from magaisil.report import Job, Run
from magaisil.report.markdown import write_markdown
from magaisil.report.runs import load_runs
from magaisil.report.workload import (
    Assumption,
    figure,
    load_assumption,
    near_unlimited,
    points,
    sentences,
    session_minutes,
    write_figure,
)
from magaisil.report.workload_markdown import markdown
from magaisil.training.tracking import Tracker

AGENTS = ("leader_0", "follower_0")
LEVELS = {"optimal": {"leader": 200.0, "follower": 180.0}, "suboptimal": {"leader": 150.0, "follower": 140.0}}
PNG = b"\x89PNG\r\n\x1a\n"
ASSUME = Assumption(4.0, "Christiano et al. 2017")


def run(label: str, seed: int, final: float, asked: float, trainer: dict, run_dir: Path | None = None) -> Run:
    """A run whose training curve climbs from 100 to ``final`` over 200 episodes, then stays there."""
    rng = np.random.default_rng(seed)
    curve = np.concatenate([np.linspace(100.0, final, 200), np.full(100, final)])
    return Run(
        job=Job(
            overrides=(),
            algo="magaisil",
            demos="suboptimal",
            seed=seed,
            label=label,
            trainer=trainer,
            run_dir=run_dir,
        ),
        run_id=f"{label}{seed}",
        curves={
            a: curve + rng.normal(0.0, 1.0, curve.size) - (10.0 if a.startswith("f") else 0.0) for a in AGENTS
        },
        success=np.ones(curve.size),
        end_reasons=np.zeros(curve.size),
        wall_s=10.0,
        start_ms=0,
        end_ms=1,
        asked=asked + seed,
    )


def sim(budget, selector="all", **noise) -> dict:
    return {"name": "simulated", "budget": budget, "selector": selector, "beta": None, "epsilon": 0.0} | noise


def study() -> list[Run]:
    """Random needs 500 answers to beat the sub-optimal demos (150 / 140), the discriminator 150."""
    rows = [
        ("magaisil-suboptimal", None, "all", 1800, 205.0),
        ("b50-random", 50, "random", 50, 140.0),
        ("b150-random", 150, "random", 150, 145.0),
        ("b500-random", 500, "random", 500, 190.0),
        ("b50-disc", 50, "discriminator", 50, 145.0),
        ("b150-disc", 150, "discriminator", 150, 185.0),
        ("b500-disc", 500, "discriminator", 500, 200.0),
    ]
    runs = [
        run(label, s, final, asked, sim(budget, sel))
        for label, budget, sel, asked, final in rows
        for s in (0, 1, 2)
    ]
    runs += [run("b150-disc-eps", s, 170.0, 150, sim(150, "discriminator", epsilon=0.1)) for s in (0, 1, 2)]
    return runs


def test_points_by_budget_and_selector_with_claim_1():
    pts = {p.label: p for p in points(study(), LEVELS)}
    assert set(pts) == {
        "magaisil-suboptimal",
        "b50-random",
        "b150-random",
        "b500-random",
        "b50-disc",
        "b150-disc",
        "b500-disc",
        "b150-disc-eps",
    }
    assert (pts["b150-disc"].budget, pts["b150-disc"].selector, pts["b150-disc"].seeds) == (
        150,
        "discriminator",
        3,
    )
    assert pts["b150-disc"].asked.mean == pytest.approx(151.0)  # 150, 151, 152
    assert pts["b150-disc-eps"].noise == "mistake eps=0.1"
    claim = {k: p.claim1 for k, p in pts.items()}
    assert claim == {
        "magaisil-suboptimal": True,
        "b50-random": False,
        "b150-random": False,
        "b500-random": True,
        "b50-disc": False,
        "b150-disc": True,
        "b500-disc": True,
        "b150-disc-eps": True,
    }
    # 95 % of the optimal level (190 / 171): reached by the unlimited row, never at a budget of 50
    assert pts["magaisil-suboptimal"].reached["leader_0"] is not None
    assert pts["b50-random"].reached == {"leader_0": None, "follower_0": None}


def test_the_three_sentences():
    first, second, third = sentences(points(study(), LEVELS), ASSUME)
    assert "about 151 answers per run suffice (discriminator selector, budget 150)" in first
    assert (
        "the discriminator selector needs fewer answers for claim 1 (discriminator 151, random 501" in second
    )
    assert "at 4 s per answer (Christiano et al. 2017), the answers claim 1 needs (151)" in third
    assert "about 10 minutes per run" in third  # 151 x 4 s


def test_sentences_when_nothing_meets_claim_1():
    runs = [run("b50-random", s, 140.0, 50, sim(50, "random")) for s in (0, 1)]
    first, second, third = sentences(points(runs, LEVELS), ASSUME)
    assert first.startswith("**Answers for claim 1**: no row met claim 1")
    assert "fewer than two selectors" in second
    assert "the largest number of answers tried (50)" in third


def test_rows_outside_the_study_are_left_to_the_main_report():
    other = run("magail-optimal", 0, 200.0, float("nan"), sim(None))
    other.job.algo, other.job.demos = "magail", "optimal"
    bc = run("magaisil_bc_assist-suboptimal", 0, 200.0, 1800, sim(None))
    assert points([other, bc], LEVELS) == []
    unlimited = [run("magaisil-suboptimal", s, 200.0, 1800, sim(None)) for s in (0, 1)]
    assert points(unlimited, LEVELS) == []  # the paper sweep alone: no workload section
    assert markdown([], ASSUME, None, Path(".")) == []


def test_person_judged_run_is_its_own_row_with_measured_minutes(tmp_path):
    log = tmp_path / "decisions.jsonl"
    rows = [
        {"offer_id": 0, "source": "browser", "accepted": True, "shown_at": 100.0, "answered_at": 130.0},
        {"offer_id": 1, "source": "browser", "accepted": False, "shown_at": 130.0, "answered_at": 160.0},
        {"offer_id": 2, "source": "unseen", "accepted": False, "shown_at": None, "answered_at": None},
        {"offer_id": 3, "source": "dropped", "accepted": None},  # a log from before the times
    ]
    log.write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert session_minutes(log) == pytest.approx(1.0)
    person = run(
        "magaisil-suboptimal-person",
        0,
        180.0,
        40,
        {"name": "browser", "budget": 40, "selector": "all"},
        tmp_path,
    )
    (p,) = points([person], LEVELS)
    assert (p.judge, p.minutes, p.budget) == ("browser", pytest.approx(1.0), 40)
    table = markdown([p], ASSUME, None, tmp_path)
    assert any(
        "| `magaisil-suboptimal-person` | browser | 40 | all | 1 |" in line and "1.0 (measured)" in line
        for line in table
    )


def test_figure_and_report_section(tmp_path):
    pts = points(study(), LEVELS)
    figure = write_figure(pts, LEVELS, tmp_path)
    assert figure.name == "workload.png" and figure.read_bytes()[:8] == PNG
    section = markdown(pts, ASSUME, figure, tmp_path)
    assert section[0] == "## How many answers the method needs (workload study)"
    assert "![Answers against results](workload.png)" in section
    assert sum(line.startswith("| `") for line in section) == 8
    report = write_markdown(
        tmp_path / "report.md",
        sweep_dir=tmp_path,
        runs=[],
        missing=[],
        rows=[],
        levels=LEVELS,
        eval_episodes=1,
        curves=[],
        task_figures={},
        report_s=1.0,
        extra=section,
    ).read_text()
    assert report.index("## How many answers the method needs") < report.index("## Missing runs")


def test_the_assumption_is_config_with_its_source():
    assumption = load_assumption()
    assert assumption.seconds_per_answer == 4.0 and "Christiano et al. 2017" in assumption.source
    assert 0 < assumption.page_seconds_per_answer < 1 and "review_page_latency" in assumption.page_source
    third = sentences(points(study(), LEVELS), assumption)[2]
    assert third.endswith(f"The page itself adds 23 ms per answer ({assumption.page_source}).")


LEARNED_CFG = {"enabled": True, "decide": True, "query": "uncertainty"}


def learned_run(label, seed, final, asked, trainer, agreement=0.9, deciding=1.0) -> Run:
    """A learned-judge row's run with its ``judge/learned_*`` metrics (last values)."""
    r = run(label, seed, final, asked, trainer)
    r.judge = {
        "learned_decisions": 300.0 + 10 * seed,
        "learned_agreement": agreement + 0.01 * seed,
        "learned_precision": 0.95,
        "learned_deciding": deciding,
    }
    return r


def learned_study() -> list[Run]:
    """The committed study plus the learned judge's rows: with it, 50 answers meet claim 1 (the discriminator
    needs 150 without it); 25 never reach the level; the two ablations and a noise row at 100."""
    runs = study()
    rows = [
        ("b25-disc-learned", 25, 25, 145.0, {}),
        ("b50-disc-learned", 50, 50, 185.0, {}),
        ("b100-disc-learned", 100, 100, 195.0, {}),
        ("b100-pseudo", 100, 100, 180.0, {"query": "selector"}),
        ("b100-queries", 100, 100, 150.0, {"decide": False}),
    ]
    for label, budget, asked, final, mode in rows:
        trainer = sim(budget, "discriminator") | {"learned": LEARNED_CFG | mode}
        runs += [learned_run(label, s, final, asked, trainer) for s in (0, 1, 2)]
    noisy = sim(100, "discriminator", epsilon=0.1) | {"learned": LEARNED_CFG}
    runs += [learned_run("b100-eps-learned", s, 170.0, 100, noisy, 0.6, float(s > 0)) for s in (0, 1, 2)]
    return runs


def test_learned_rows_their_mode_and_the_judge_metrics():
    pts = {p.label: p for p in points(learned_study(), LEVELS)}
    modes = {k: p.learned for k, p in pts.items() if p.learned}
    assert modes == {
        "b25-disc-learned": "learned judge",
        "b50-disc-learned": "learned judge",
        "b100-disc-learned": "learned judge",
        "b100-pseudo": "pseudo-labels only",
        "b100-queries": "uncertainty queries only",
        "b100-eps-learned": "learned judge",
    }
    assert (
        pts["b150-disc"].learned == "" and pts["b150-disc"].agreement.n == 0
    )  # no learned judge: no columns
    p = pts["b50-disc-learned"]
    assert (p.budget, p.selector, p.seeds, p.noise) == (50, "discriminator", 3, "")
    assert p.agreement.mean == pytest.approx(0.91) and p.agreement.n == 3  # 0.90, 0.91, 0.92
    assert p.precision.mean == pytest.approx(0.95) and p.decisions.mean == pytest.approx(310.0)
    assert p.claim1 and p.stopped == 0
    assert pts["b100-eps-learned"].noise == "mistake eps=0.1" and pts["b100-eps-learned"].stopped == 1
    table = markdown(list(pts.values()), ASSUME, None, Path("."))
    header = next(line for line in table if line.startswith("| Row |"))
    assert (
        "| Learned judge | Its decisions | Agreement with the trainer | Precision of its accepts |" in header
    )
    row = next(line for line in table if line.startswith("| `b50-disc-learned` |"))
    assert "| learned judge | 310.0 ± " in row and "| 0.91 ± " in row and "| 0.95 ± 0.00 |" in row
    assert header.count("|") == row.count("|") == table[table.index(header) + 1].count("|")
    plain = next(line for line in table if line.startswith("| `b150-disc` |"))
    assert "| – | – | – | – |" in plain
    eps = next(line for line in table if line.startswith("| `b100-eps-learned` |"))
    assert "(stopped deciding in 1 of 3 seeds)" in eps
    # a sweep without a learned row keeps its table as it was
    old = next(
        line for line in markdown(points(study(), LEVELS), ASSUME, None, Path(".")) if "| Row |" in line
    )
    assert "Learned judge" not in old


def test_sentences_with_and_without_the_learned_judge():
    first, second, third = sentences(points(learned_study(), LEVELS), ASSUME)
    assert first.startswith("**Answers for claim 1**: without the learned judge, about 151 answers per run")
    assert "with it, about 51 answers per run suffice (discriminator selector, budget 50)" in first
    assert "(26, 51, 101 per run)" in first  # the learned rows tried (the ablations are not the judge)
    assert "discriminator 151, random 501" in second  # the selectors compared without the learned judge
    assert (
        "without the learned judge, the answers claim 1 needs (151) cost a person about 10 minutes" in third
    )
    assert "with the learned judge, the answers claim 1 needs (51) cost a person about 3 minutes" in third


def test_sentences_say_by_how_much_no_budget_keeps_claim_1():
    runs = [run("b50-random", s, 140.0, 50, sim(50, "random")) for s in (0, 1)]
    runs += [run("b150-random", s, 146.0, 150, sim(150, "random")) for s in (0, 1)]
    learned = sim(50, "random") | {"learned": LEARNED_CFG}
    runs += [learned_run("b50-learned", s, 141.0, 50, learned) for s in (0, 1)]
    pts = points(runs, LEVELS)
    first = sentences(pts, ASSUME)[0]
    closest = next(p for p in pts if p.label == "b150-random")
    agent = min(closest.margin, key=closest.margin.get)
    miss = -closest.margin[agent]
    assert miss > 0 and agent == "follower_0"  # the follower ends 10 below the leader: 136 against 140
    assert "without the learned judge, no row met claim 1" in first
    assert (
        f"the closest, {closest.asked.mean:.0f} answers (random selector, budget 150; no), misses it by "
        f"{miss:.1f}: follower_0 ends at {closest.final[agent].mean:.1f}" in first
    )
    assert f"against {LEVELS['suboptimal']['follower']:.1f}" in first
    assert (
        "; with it, no row met claim 1 at any number of answers tried (50 per run; claim 1 no at 50); the "
        "closest, 50" in first
    )
    assert "the largest number of answers tried (150)" in sentences(pts, ASSUME)[2]
    ablation = sim(50, "random") | {"learned": LEARNED_CFG | {"decide": False}}
    only = points([learned_run("b50-queries", s, 141.0, 50, ablation) for s in (0, 1)], LEVELS)
    assert sentences(only, ASSUME) == [
        "**Answers for claim 1**: only the learned judge's ablations are in this sweep; see the table."
    ]
    assert figure(only, LEVELS) is not None  # a marker per row, no line


def test_claim_1_needs_names_the_fewest_row_both_halves_keep():
    """The replication protocol: a row met on all seeds but fragile on the halves is named with its verdict,
    and the fewest row whose halves both keep claim 1 beside it."""
    runs = [run("b500-disc", s, 200.0, 500, sim(500, "discriminator")) for s in range(8)]
    finals = (152.0, 178.0, 152.0, 178.0, 170.0, 170.0, 170.0, 170.0)  # the first half's interval dips
    runs += [run("b50-disc", s, f, 50, sim(50, "discriminator")) for s, f in enumerate(finals)]
    pts = {p.label: p for p in points(runs, LEVELS)}
    b50, b500 = pts["b50-disc"], pts["b500-disc"]
    assert b50.claim1 and b50.claim1_halves == ("inconclusive", "yes") and b50.claim1_verdict == "fragile"
    assert b500.claim1_verdict == "yes"
    first = sentences(list(pts.values()), ASSUME)[0]
    assert f"about {b50.asked.mean:.0f} answers per run suffice" in first
    assert "(on two halves of its seeds: fragile)" in first
    assert (
        f"; the fewest that both halves keep: {b500.asked.mean:.0f} (discriminator selector, budget 500)"
        in first
    )


def _bottom_points(fig, col: int, gid: str) -> list[tuple[float, float]]:
    ax = fig.axes[len(fig.axes) // 2 + col]  # the lower row of panels
    return [xy for line in ax.get_lines() if line.get_gid() == gid for xy in line.get_xydata().tolist()]


def test_figure_has_both_curves_and_a_point_per_row_in_the_lower_panels(tmp_path):
    pts = points(learned_study(), LEVELS)
    fig = figure(pts, LEVELS)
    # one legend below the panels, none inside an axis (there it covered the points)
    assert len(fig.legends) == 1 and all(ax.get_legend() is None for ax in fig.axes)
    names = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "selector: discriminator" in names and "selector: discriminator, learned judge" in names
    assert (
        "pseudo-labels only, discriminator" in names
        and "mistake eps=0.1, learned judge, discriminator" in names
    )
    for col, agent in enumerate(AGENTS):
        reached = _bottom_points(fig, col, "reached")
        never = _bottom_points(fig, col, "never")
        # every row once (the unlimited row ends both selectors' lines without the learned judge: twice)
        rows = [p for p in pts if p.reached[agent] is not None] + [pts[0]] * (
            pts[0].reached[agent] is not None
        )
        assert pts[0].label == "magaisil-suboptimal"
        assert sorted(map(tuple, reached)) == sorted((p.asked.mean, p.reached[agent]) for p in rows)
        assert sorted(x for x, _ in never) == sorted(p.asked.mean for p in pts if p.reached[agent] is None)
        assert len(reached) > 1 and never  # several rows reach the level, some never do
        assert {y for _, y in never} == {1.1 * 300}  # the "never" line above the 300 episodes run
        assert all(y < 300 for _, y in reached)
    ax = fig.axes[len(AGENTS)]
    assert "never" in [t.get_text() for t in ax.texts]
    path = write_figure(pts, LEVELS, tmp_path)
    assert path == tmp_path / "workload.png" and path.read_bytes()[:8] == PNG
    section = markdown(pts, ASSUME, path, tmp_path)
    assert "![Answers against results](workload.png)" in section
    assert sum(line.startswith("| `") for line in section) == 8 + 6


def test_the_judge_metrics_are_read_back_from_mlflow(tmp_path, empty_db):
    """``judge/learned_*`` as the loop logs them (cumulative, once per batch): the report reads each
    metric's last value into ``Run.judge``, and the row's agreement from there."""
    shutil.copy(empty_db, tmp_path / "mlflow.db")
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    t = Tracker(uri, "workload", "learned")
    t.set_tag("run_dir", str(tmp_path / "seed0"))
    rows = [(e, {f"eval_return/{a}": 180.0 for a in AGENTS}) for e in range(60)]
    rows += [
        (10, {"judge/asked": 20.0, "judge/learned_decisions": 5.0, "judge/learned_agreement": 1.0}),
        (59, {"judge/asked": 48.0, "judge/learned_decisions": 90.0, "judge/learned_agreement": 0.8}),
    ]
    t.log_metrics(rows)
    t.end()
    trainer = sim(50, "discriminator") | {"learned": LEARNED_CFG}
    job = Job((), tmp_path, "magaisil", "suboptimal", 0, tmp_path / "seed0", "workload", uri, "b50", trainer)
    (r,), missing = load_runs([job], tmp_path / "ckpt")
    assert missing == [] and r.asked == 48.0
    assert r.judge["learned_decisions"] == 90.0 and r.judge["learned_agreement"] == 0.8
    (p,) = points([r], LEVELS)
    assert (p.learned, p.agreement.mean, p.decisions.mean) == ("learned judge", 0.8, 90.0)


def test_as_good_as_unlimited_names_the_fewest_answers_within_its_intervals():
    """The "as good as unlimited" target: every agent's training-return mean at or above the lower end of the
    unlimited row's interval (here 205 / 195, three seeds); without a row there, the closest and its gap."""
    pts = points(study(), LEVELS)
    unlimited = next(p for p in pts if p.budget is None)
    text = near_unlimited(pts)
    assert text.startswith("**As good as unlimited**: the fewest answers whose training returns lie within")
    assert f"leader_0 {unlimited.final['leader_0'].mean:.1f} [{unlimited.final['leader_0'].low:.1f}, " in text
    closest = next(p for p in pts if p.label == "b500-disc")  # 200 / 190: the highest budgeted row
    agent = min(closest.final, key=lambda a: closest.final[a].mean - unlimited.final[a].low)
    gap = unlimited.final[agent].low - closest.final[agent].mean
    assert (
        "without the learned judge, none of the rows tried (51, 51, 151, 151, 501, 501 per run); the "
        f"closest, 501 answers (discriminator selector, budget 500), has {agent} at "
        f"{closest.final[agent].mean:.1f}, {gap:.1f} below." in text
    )
    learned = sim(100, "discriminator") | {"learned": LEARNED_CFG}
    runs = study() + [learned_run("b100-learned", s, 206.0, 100, learned) for s in (0, 1, 2)]
    text = near_unlimited(points(runs, LEVELS))
    assert text.endswith(
        "; with it, 101 answers (discriminator selector, budget 100; rows tried: 101 per run)."
    )
    section = markdown(points(runs, LEVELS), ASSUME, None, Path("."))
    assert section[5] == text  # after the title and the three sentences
    assert near_unlimited([p for p in points(study(), LEVELS) if p.budget is not None]) is None


def test_claim_1_of_a_row_follows_the_main_reports_rule_and_seed_counts_are_said():
    """An interval straddling the sub-optimal level is inconclusive, never no (the committed unlimited row's
    "no: fragile" was this case); a sentence over rows of different seed counts names each row's count."""
    # follower ends at final - 10 with seed-to-seed spread: 128-152 around the 140 level: straddles
    runs = [run("magaisil-suboptimal", s, f, 1000, sim(None)) for s, f in enumerate((138.0, 150.0, 162.0))]
    runs += [run("b50-random", s, 120.0, 50, sim(50, "random")) for s in range(5)]
    pts = {p.label: p for p in points(runs, LEVELS)}
    unlimited, b50 = pts["magaisil-suboptimal"], pts["b50-random"]
    assert (unlimited.claim1_whole, unlimited.claim1, b50.claim1_whole) == ("inconclusive", False, "no")
    assert unlimited.claim1_verdict == "inconclusive"  # the protocol keeps an undecided whole undecided
    first = sentences(list(pts.values()), ASSUME)[0]
    assert "(52 (5 seeds), 1001 (3 seeds) per run; claim 1 no at 52; inconclusive at 1001)" in first
    assert "budget unlimited; inconclusive), misses it by" in first
    section = "\n".join(markdown(list(pts.values()), ASSUME, None, Path(".")))
    row = next(line for line in section.splitlines() if line.startswith("| `magaisil-suboptimal`"))
    assert "| inconclusive |" in row and "| no" not in row
    one = points([run("b50-random", 0, 170.0, 50, sim(50, "random"))], LEVELS)[0]
    assert one.claim1_whole == one.claim1_verdict == "needs >= 2 seeds" and not one.claim1
