"""How many answers the method needs: results against the number of trainer answers asked.

The rows of ``conf/experiment/workload.yaml`` are faithful MAGAISIL from sub-optimal demonstrations with a
query budget (``trainer.budget``) and a selector (``trainer.selector``), the unlimited row (every successful
episode asked, the paper's setting) and the B-Pref noise models at one budget; a person-judged run in the
sweep (``trainer=console|browser``) is a row of its own, with the minutes its decision log records. The rows
of ``conf/experiment/workload_learned.yaml`` add a learned judge (``trainer.learned``, :func:`learned_of`:
the whole judge, or its ablations "pseudo-labels only" and "uncertainty queries only"), with its decisions,
its agreement with the trainer and its precision from the runs' ``judge/learned_*`` metrics. Each row
is one point: the answers asked (the ``judge/asked`` metric, mean over seeds) against the final training
return (last 50 episodes) and the episodes until the 50-episode training mean first reaches 95 % of the
optimal demonstrations' level. The time per answer is an assumption with its source
(``conf/report/workload.yaml``); no person judged the simulated rows. The figure is drawn by
:mod:`.workload_figure`."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from matplotlib.figure import Figure

from magaisil.envs.core import group_of
from magaisil.report.labels import SIL
from magaisil.report.replication import (
    FRAGILE,
    MIN_HALF,
    Split,
    decide,
    load_split,
    main_and_held,
    restrict,
    split_seeds,
)
from magaisil.report.rows import (
    FINAL_EPISODES,
    NO_SUMMARY,
    Summary,
    by_label,
    first_reached,
    stack_curves,
    summarize,
)
from magaisil.report.runs import Run
from magaisil.report.verdicts import MIN_SEEDS, NEEDS, NOT_JUDGED, above, combine
from magaisil.report.workload_figure import study_figure

CONF = Path(__file__).resolve().parents[2] / "conf" / "report" / "workload.yaml"
LEVEL_SHARE = 0.95  # episodes until 95 % of the optimal demonstrations' level, as the main report
PEOPLE = ("console", "browser")


@dataclass(frozen=True)
class Assumption:
    """Seconds a person needs per answer, and where that number comes from; the page's own measured
    latency per answer beside it."""

    seconds_per_answer: float
    source: str
    page_seconds_per_answer: float | None = None
    page_source: str = ""


def load_assumption(path: Path = CONF) -> Assumption:
    cfg = yaml.safe_load(path.read_text(encoding="utf-8"))
    seconds = float(cfg["seconds_per_answer"])
    if not seconds > 0:
        raise ValueError(f"{path}: seconds_per_answer must be > 0, got {seconds}")
    page = cfg.get("page_seconds_per_answer")
    return Assumption(
        seconds, str(cfg["source"]), None if page is None else float(page), str(cfg.get("page_source", ""))
    )


LEARNED = "learned judge"  # it decides the offers it is sure about, the questions go where it is unsure
PSEUDO_LABELS = "pseudo-labels only"  # it decides, the questions stay the selector's (SURF's half)
QUERIES_ONLY = "uncertainty queries only"  # it decides nothing, only steers the questions (PEBBLE's half)


@dataclass
class Point:
    """One row of the study: its trainer settings and what its seeds reached."""

    label: str
    judge: str  # simulated | console | browser
    budget: int | None
    selector: str
    noise: str  # "" (rational), "mistake eps=0.1", "stochastic beta=0.1"
    seeds: int
    asked: Summary
    final: dict[str, Summary]  # agent -> training return, last 50 episodes
    reached: dict[str, int | None]  # agent -> episodes to 95 % of the optimal level (seed-mean curve)
    minutes: float | None = None  # a person's time on the offers (shown to answered), person-judged rows
    learned: str = ""  # "" (no learned judge), LEARNED, PSEUDO_LABELS or QUERIES_ONLY
    episodes: int = 0  # training episodes of the seed-mean curve (the shortest seed's)
    # the learned judge's decisions, its agreement with the trainer on the audited ones and the precision
    # of its audited accepts, over seeds (``judge/learned_*``, last value); the seeds where it stopped
    decisions: Summary = NO_SUMMARY
    agreement: Summary = NO_SUMMARY
    precision: Summary = NO_SUMMARY
    stopped: int = 0
    claim1: bool = field(init=False, default=False)
    # claim 1 on all (main) seeds by the main report's rule: yes, no or inconclusive (an interval straddling
    # the level), "needs >= 2 seeds" with one seed
    claim1_whole: str = field(init=False, default=NEEDS)
    # claim 1 under the replication protocol: yes / no where both halves of the seeds agree, else fragile
    # (unreplicated with fewer than two seeds a half); the halves' verdicts beside it
    claim1_verdict: str = field(init=False, default=NEEDS)
    claim1_halves: tuple[str, str] = field(init=False, default=("", ""))
    # agent -> lower end of its training-return interval minus the sub-optimal level (< 0: claim 1 missed)
    margin: dict[str, float] = field(init=False, default_factory=dict)

    def judge_claim1(self, suboptimal: Mapping[str, float], split: Split | None = None) -> None:
        """Claim 1 by the main report's rule (:func:`.verdicts.above`): yes where every agent's
        training-return interval lies above the sub-optimal demonstrations', no where one lies below, else
        inconclusive; on all main seeds (``claim1_whole``, ``claim1``) and on each half of them
        (``claim1_verdict``, :mod:`.replication`)."""

        def verdict(final: Mapping[str, Summary]) -> str:
            if not final or min(s.n for s in final.values()) < MIN_SEEDS:
                return NEEDS
            return combine(above(s, suboptimal[group_of(a)]) for a, s in final.items())

        split = split or load_split()
        seeds = sorted({i for s in self.final.values() for i in (s.seeds or range(s.n))})
        main = main_and_held(seeds, split)[0]
        final = (
            {a: restrict(s, main) for a, s in self.final.items()} if len(main) < len(seeds) else self.final
        )
        self.margin = {a: s.low - suboptimal[group_of(a)] for a, s in final.items() if s.n > 0}
        self.claim1_whole = verdict(final)
        self.claim1 = self.claim1_whole == "yes"
        halves = split_seeds(seeds, split)
        if min(len(h) for h in halves) < MIN_HALF:
            self.claim1_verdict = decide(self.claim1_whole, NOT_JUDGED, NOT_JUDGED)
            return
        found = [verdict({a: restrict(s, h) for a, s in final.items()}) for h in halves]
        self.claim1_halves = (found[0], found[1])
        self.claim1_verdict = decide(self.claim1_whole, *found)


def learned_of(trainer: Mapping) -> str:
    """Which learned judge a row's trainer config has (``trainer.learned``, conf/variant/learned_judge.yaml):
    "" without one, else the whole judge or one of the two ablations of its parts."""
    cfg = trainer.get("learned") or {}
    if not cfg.get("enabled", False):
        return ""
    if not cfg.get("decide", True):
        return QUERIES_ONLY
    return PSEUDO_LABELS if cfg.get("query", "uncertainty") == "selector" else LEARNED


def noise_of(trainer: Mapping) -> str:
    if trainer.get("beta") is not None:
        return f"stochastic beta={trainer['beta']:g}"
    if trainer.get("epsilon"):
        return f"mistake eps={trainer['epsilon']:g}"
    return ""


def is_study_run(run: Run) -> bool:
    """Faithful MAGAISIL from sub-optimal demos: the unlimited row, budgeted rows and person-judged ones."""
    trainer = run.job.trainer or {}
    if run.job.algo != "magaisil" or run.job.demos != "suboptimal":
        return False
    return run.job.key == SIL or trainer.get("budget") is not None or trainer.get("name") in PEOPLE


def session_minutes(decision_log: Path) -> float | None:
    """Minutes a person spent on the offers they answered (shown to answered, from the decision log)."""
    if not decision_log.is_file():
        return None
    total = 0.0
    for line in decision_log.read_text(encoding="utf-8").splitlines():
        d = json.loads(line)
        if d.get("shown_at") is not None and d.get("answered_at") is not None:
            total += d["answered_at"] - d["shown_at"]
    return total / 60.0


def points(runs: Sequence[Run], levels: Mapping[str, Mapping[str, float]]) -> list[Point]:
    """The study's rows among ``runs`` (others are left to the main report); none without a budgeted or
    person-judged row."""
    out = []
    for label, group in by_label([r for r in runs if is_study_run(r)]).items():
        trainer = group[0].job.trainer or {}
        agents = group[0].agents
        ids = [r.job.seed if r.job.seed is not None else k for k, r in enumerate(group)]
        final = {
            a: summarize([np.nanmean(r.curves[a][-FINAL_EPISODES:]) for r in group], ids) for a in agents
        }
        reached = {
            a: first_reached(
                stack_curves([r.curves[a] for r in group], shortest=True),
                LEVEL_SHARE * levels["optimal"][group_of(a)],
            )
            for a in agents
        }
        minutes = None
        if trainer.get("name") in PEOPLE:
            found = [session_minutes(r.job.run_dir / "decisions.jsonl") for r in group if r.job.run_dir]
            minutes = float(np.mean([m for m in found if m is not None])) if any(found) else None
        learned = learned_of(trainer)
        point = Point(
            label=label,
            judge=str(trainer.get("name", "simulated")),
            budget=trainer.get("budget"),
            selector=str(trainer.get("selector", "all")),
            noise=noise_of(trainer),
            seeds=len(group),
            asked=summarize([r.asked for r in group]),
            final=final,
            reached=reached,
            minutes=minutes,
            learned=learned,
            episodes=min((r.curves[a].size for r in group for a in agents), default=0),
        )
        if learned:
            point.decisions, point.agreement, point.precision = (
                summarize([r.judge.get(f"learned_{key}", math.nan) for r in group], ids)
                for key in ("decisions", "agreement", "precision")
            )
            point.stopped = sum(r.judge.get("learned_deciding") == 0.0 for r in group)
        point.judge_claim1(levels["suboptimal"])
        out.append(point)
    if not any(p.budget is not None or p.judge in PEOPLE for p in out):
        return []  # the paper sweep's unlimited row alone is no study: its report stays as it was
    return sorted(out, key=lambda p: (p.judge != "simulated", p.noise, p.learned, p.selector, p.asked.mean))


def figure(pts: Sequence[Point], levels: Mapping[str, Mapping[str, float]]) -> Figure | None:
    """Final training return and episodes to 95 % of the optimal level against answers asked, per agent
    (:func:`.workload_figure.study_figure`): a line per selector without and with the learned judge."""
    return study_figure(pts, levels, LEVEL_SHARE, ("", LEARNED)) if pts else None


def write_figure(pts: Sequence[Point], levels: Mapping[str, Mapping[str, float]], out: Path) -> Path | None:
    """:func:`figure`, saved as ``workload.png`` in ``out``."""
    fig = figure(pts, levels)
    if fig is None:
        return None
    path = out / "workload.png"
    fig.savefig(path, dpi=110)
    return path


def _fewest(pts: Sequence[Point], verdict: bool = False) -> Point | None:
    """The row asking the fewest answers that meets claim 1 on all seeds (``verdict``: decided yes by the
    replication protocol, both halves of its seeds keeping it too)."""
    met = [p for p in pts if (p.claim1_verdict == "yes" if verdict else p.claim1)]
    return min(met, key=lambda p: p.asked.mean) if met else None


def _row(p: Point) -> str:
    return f"{p.selector} selector, budget {p.budget or 'unlimited'}"


def _tried(rows: Sequence[Point]) -> str:
    """The answers of the rows tried, each with its seed count where the rows' counts differ (a sentence
    never sets rows judged at different seed counts side by side without saying so)."""
    ordered = sorted(rows, key=lambda p: p.asked.mean)
    mixed = len({p.seeds for p in rows}) > 1
    return ", ".join(f"{p.asked.mean:.0f}" + (f" ({p.seeds} seeds)" if mixed else "") for p in ordered)


def _verdicts(rows: Sequence[Point]) -> str:
    """Claim 1's verdict per row that did not meet it, by verdict: inconclusive is never counted as no."""
    found: dict[str, list[str]] = {}
    for p in sorted(rows, key=lambda p: p.asked.mean):
        found.setdefault(p.claim1_whole, []).append(f"{p.asked.mean:.0f}")
    return "; ".join(f"{v} at {', '.join(at)}" for v, at in found.items())


def _need(rows: Sequence[Point], define: bool = True) -> str:
    """How many answers claim 1 needs among ``rows``, with the replication protocol's verdict; where no
    row meets it, the closest row and by how much its worst agent's interval misses the sub-optimal level
    (``define``: say what claim 1 asks)."""
    tried = _tried(rows)
    best = _fewest(rows)
    if best is not None:
        text = (
            f"about {best.asked.mean:.0f} answers per run suffice ({_row(best)}): the fewest of the rows "
            f"tried ({tried} per run) whose training-return intervals all lie above the sub-optimal level "
            f"(on two halves of its seeds: {best.claim1_verdict})"
        )
        decided = _fewest(rows, verdict=True)
        if decided is not None and decided is not best:
            text += f"; the fewest that both halves keep: {decided.asked.mean:.0f} ({_row(decided)})"
        elif decided is None and best.claim1_verdict == FRAGILE:
            text += "; no row's halves both keep it"
        return text
    what = " (every agent's training-return interval above the sub-optimal demonstrations')" if define else ""
    text = (
        f"no row met claim 1{what} at any number of answers tried ({tried} per run; claim 1 "
        f"{_verdicts(rows)})"
    )
    closest = max(rows, key=lambda p: min(p.margin.values(), default=-math.inf))
    if not closest.margin:
        return text
    agent = min(closest.margin, key=closest.margin.get)
    low, miss = closest.final[agent].low, -closest.margin[agent]
    return (
        f"{text}; the closest, {closest.asked.mean:.0f} answers ({_row(closest)}; {closest.claim1_whole}), "
        f"misses it by {miss:.1f}: {agent} ends at {closest.final[agent].mean:.1f}, its interval's lower end "
        f"{low:.1f} against {low + miss:.1f}"
    )


def sentences(pts: Sequence[Point], assumption: Assumption) -> list[str]:
    """The study's three answers: how many answers claim 1 needs (with and without the learned judge, where
    the sweep has both), which selector needs fewer, and what that costs a person in minutes."""
    rational = [p for p in pts if p.judge == "simulated" and not p.noise]
    plain = [p for p in rational if not p.learned]
    learned = [p for p in rational if p.learned == LEARNED]
    if not rational:
        return ["No row of the workload study is in this sweep."]
    if not plain and not learned:
        return [
            "**Answers for claim 1**: only the learned judge's ablations are in this sweep; see the table."
        ]
    if learned:
        without = _need(plain) if plain else "no row without it is in this sweep"
        with_it = _need(learned, define=False)
        first = f"**Answers for claim 1**: without the learned judge, {without}; with it, {with_it}."
    else:
        first = f"**Answers for claim 1**: {_need(plain)}."
    per_selector = {
        s: _fewest([p for p in plain if p.selector == s or p.budget is None])
        for s in sorted({p.selector for p in plain if p.budget is not None})
    }
    if len(per_selector) < 2:
        second = "**Selectors**: fewer than two selectors with a budget in this sweep; nothing to compare."
    else:
        needs = {s: (p.asked.mean if p else math.inf) for s, p in per_selector.items()}
        ranked = sorted(needs, key=needs.get)
        text = ", ".join(f"{s} {'never' if math.isinf(n) else f'{n:.0f}'}" for s, n in needs.items())
        if math.isinf(needs[ranked[0]]):
            second = f"**Selectors**: neither selector met claim 1 within the budgets tried ({text})."
        elif needs[ranked[0]] == needs[ranked[1]]:
            second = f"**Selectors**: both selectors need the same number of answers ({text})."
        else:
            second = (
                f"**Selectors**: the {ranked[0]} selector needs fewer answers for claim 1 ({text} answers)."
            )
    costs = []
    for rows, name in ((plain, "without the learned judge"), (learned, "with the learned judge")):
        if not rows:
            continue
        best = _fewest(rows)
        n = best.asked.mean if best else max(p.asked.mean for p in rows)
        what = "the answers claim 1 needs" if best else "the largest number of answers tried"
        minutes = n * assumption.seconds_per_answer / 60
        said = f"{what} ({n:.0f}) cost a person about {minutes:.0f} minutes per run"
        costs.append(f"{name}, {said}" if learned else said)
    third = (
        f"**A person's time**: at {assumption.seconds_per_answer:g} s per answer ({assumption.source}), "
        f"{'; '.join(costs)} (assumed: no person judged these runs)."
    )
    if assumption.page_seconds_per_answer is not None:
        third += (
            f" The page itself adds {1000 * assumption.page_seconds_per_answer:.0f} ms per answer "
            f"({assumption.page_source})."
        )
    return [first, second, third]


def _near(rows: Sequence[Point], floor: Mapping[str, float]) -> str:
    """The fewest answers among ``rows`` whose every agent's training-return mean reaches ``floor`` (the
    unlimited row's interval's lower ends), or the closest row and by how much its worst agent falls short."""
    if not rows:
        return "no row in this sweep"

    def short(p: Point) -> dict[str, float]:  # agent -> mean minus the floor (< 0: below the interval)
        return {a: p.final[a].mean - floor[a] for a in floor if a in p.final and p.final[a].n > 0}

    tried = _tried(rows)
    near = [p for p in rows if (gap := short(p)) and min(gap.values()) >= 0]
    if near:
        best = min(near, key=lambda p: p.asked.mean)
        return f"{best.asked.mean:.0f} answers ({_row(best)}; rows tried: {tried} per run)"
    closest = max(rows, key=lambda p: min(short(p).values(), default=-math.inf))
    gap = short(closest)
    if not gap:
        return f"none of the rows tried ({tried} per run)"
    agent = min(gap, key=gap.get)
    return (
        f"none of the rows tried ({tried} per run); the closest, {closest.asked.mean:.0f} answers "
        f"({_row(closest)}), has {agent} at {closest.final[agent].mean:.1f}, {-gap[agent]:.1f} below"
    )


def near_unlimited(pts: Sequence[Point]) -> str | None:
    """The "as good as unlimited" target as a sentence: with how few answers the training returns lie within
    the
    unlimited row's intervals (every agent's seed mean at or above the lower end of the unlimited row's 95 %
    interval), without and with the learned judge; None without an unlimited row or budgeted rows."""
    rational = [p for p in pts if p.judge == "simulated" and not p.noise]
    unlimited = next((p for p in rational if p.budget is None and not p.learned), None)
    budgeted = [p for p in rational if p.budget is not None]
    if unlimited is None or not budgeted or not unlimited.final:
        return None
    floor = {a: s.low for a, s in unlimited.final.items() if s.n > 0}
    bounds = ", ".join(
        f"{a} {unlimited.final[a].mean:.1f} [{v:.1f}, {unlimited.final[a].high:.1f}]"
        for a, v in floor.items()
    )
    plain = [p for p in budgeted if not p.learned]
    learned = [p for p in budgeted if p.learned == LEARNED]
    text = (
        "**As good as unlimited**: the fewest answers whose training returns lie within the unlimited row's "
        f"intervals ({unlimited.asked.mean:.0f} answers, {unlimited.seeds} seeds: {bounds}; every agent's "
        f"mean at or above the lower end): without the learned judge, {_near(plain, floor)}"
    )
    return text + (f"; with it, {_near(learned, floor)}." if learned else ".")
