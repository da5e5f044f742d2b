"""How many answers the method needs (issue 15): results against the number of trainer answers asked.

The rows of ``conf/experiment/workload.yaml`` are faithful MAGAISIL from sub-optimal demonstrations with a
query budget (``trainer.budget``) and a selector (``trainer.selector``), the unlimited row (every successful
episode asked, the paper's setting) and the B-Pref noise models at one budget; a person-judged run in the
sweep (``trainer=console|browser``) is a row of its own, with the minutes its decision log records. Each row
is one point: the answers asked (the ``judge/asked`` metric, mean over seeds) against the final training
return (last 50 episodes) and the episodes until the 50-episode training mean first reaches 95 % of the
optimal demonstrations' level. The time per answer is an assumption with its source
(``conf/report/workload.yaml``); no person judged the simulated rows.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from magaisil.envs.core import group_of
from magaisil.report.labels import SIL
from magaisil.report.replication import MIN_HALF, Split, decide, load_split, restrict, split_seeds
from magaisil.report.rows import FINAL_EPISODES, Summary, by_label, first_reached, stack_curves, summarize
from magaisil.report.runs import Run
from magaisil.report.verdicts import NOT_JUDGED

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
    claim1: bool = field(init=False, default=False)
    # claim 1 under the replication protocol: yes / no where both halves of the seeds agree, else fragile
    # (unreplicated with fewer than two seeds a half); the halves' yes / no beside it
    claim1_verdict: str = field(init=False, default="no")
    claim1_halves: tuple[str, str] = field(init=False, default=("", ""))

    def judge_claim1(self, suboptimal: Mapping[str, float], split: Split | None = None) -> None:
        """Claim 1: every agent's training-return interval lies above the sub-optimal demonstrations', on
        all seeds (``claim1``) and on each half of them (``claim1_verdict``, :mod:`.replication`)."""

        def met(final: Mapping[str, Summary]) -> bool:
            return bool(final) and all(s.n > 0 and s.low > suboptimal[group_of(a)] for a, s in final.items())

        self.claim1 = met(self.final)
        whole = "yes" if self.claim1 else "no"
        seeds = sorted({i for s in self.final.values() for i in (s.seeds or range(s.n))})
        halves = split_seeds(seeds, split or load_split())
        if min(len(h) for h in halves) < MIN_HALF:
            self.claim1_verdict = decide(whole, NOT_JUDGED, NOT_JUDGED)
            return
        found = ["yes" if met({a: restrict(s, h) for a, s in self.final.items()}) else "no" for h in halves]
        self.claim1_halves = (found[0], found[1])
        self.claim1_verdict = decide(whole, *found)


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
        )
        point.judge_claim1(levels["suboptimal"])
        out.append(point)
    if not any(p.budget is not None or p.judge in PEOPLE for p in out):
        return []  # the paper sweep's unlimited row alone is no study: its report stays as it was
    return sorted(out, key=lambda p: (p.judge != "simulated", p.noise, p.selector, p.asked.mean))


def _curve_points(pts: Sequence[Point]) -> dict[str, list[Point]]:
    """Lines of the figure: per selector, the rational simulated rows by answers asked; the unlimited
    row (every offer asked) ends every line."""
    rational = [p for p in pts if p.judge == "simulated" and not p.noise]
    unlimited = [p for p in rational if p.budget is None]
    lines = {}
    for selector in sorted({p.selector for p in rational if p.budget is not None}):
        lines[selector] = sorted(
            [p for p in rational if p.selector == selector and p.budget is not None] + unlimited,
            key=lambda p: p.asked.mean,
        )
    if not lines and unlimited:
        lines["all"] = unlimited
    return lines


def write_figure(pts: Sequence[Point], levels: Mapping[str, Mapping[str, float]], out: Path) -> Path | None:
    """Final training return and episodes to 95 % of the optimal level against answers asked, per agent."""
    if not pts:
        return None
    agents = list(pts[0].final)
    fig = Figure(figsize=(5.0 * len(agents), 7.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(agents), squeeze=False)
    others = [p for p in pts if p.judge != "simulated" or p.noise]
    for col, agent in enumerate(agents):
        group = group_of(agent)
        top, bottom = axes[0, col], axes[1, col]
        for selector, line in _curve_points(pts).items():
            x = [p.asked.mean for p in line]
            top.errorbar(
                x,
                [p.final[agent].mean for p in line],
                yerr=[
                    [p.final[agent].mean - p.final[agent].low for p in line],
                    [p.final[agent].high - p.final[agent].mean for p in line],
                ],
                marker="o",
                capsize=3,
                label=f"selector: {selector}",
            )
            reached = [(p.asked.mean, p.reached[agent]) for p in line if p.reached[agent] is not None]
            bottom.plot(
                [r[0] for r in reached], [r[1] for r in reached], marker="o", label=f"selector: {selector}"
            )
        for p in others:
            name = p.noise or f"person ({p.judge})"
            top.errorbar(
                [p.asked.mean],
                [p.final[agent].mean],
                yerr=[
                    [p.final[agent].mean - p.final[agent].low],
                    [p.final[agent].high - p.final[agent].mean],
                ],
                marker="s",
                capsize=3,
                linestyle="none",
                label=f"{name}, {p.selector}",
            )
            if p.reached[agent] is not None:
                bottom.plot(
                    [p.asked.mean],
                    [p.reached[agent]],
                    marker="s",
                    linestyle="none",
                    label=f"{name}, {p.selector}",
                )
        for d, style in (("suboptimal", ":"), ("optimal", "--")):
            top.axhline(levels[d][group], color="tab:red", linestyle=style, linewidth=1, label=f"{d} demos")
        top.set_title(f"{agent}: final training return (last {FINAL_EPISODES})")
        bottom.set_title(f"{agent}: episodes to {LEVEL_SHARE:.0%} of the optimal level")
        for ax in (top, bottom):
            ax.set_xscale("log")
            ax.set_xlabel("answers asked per run (mean over seeds)")
            ax.grid(True, alpha=0.3)
        top.legend(fontsize=7)
        bottom.set_ylabel("training episodes (never: no point)")
    path = out / "workload.png"
    fig.savefig(path, dpi=110)
    return path


def _fewest(pts: Sequence[Point]) -> Point | None:
    met = [p for p in pts if p.claim1]
    return min(met, key=lambda p: p.asked.mean) if met else None


def sentences(pts: Sequence[Point], assumption: Assumption) -> list[str]:
    """The study's three answers: how many answers claim 1 needs, which selector needs fewer, and what that
    costs a person in minutes."""
    rational = [p for p in pts if p.judge == "simulated" and not p.noise]
    if not rational:
        return ["No row of the workload study is in this sweep."]
    best = _fewest(rational)
    tried = ", ".join(f"{p.asked.mean:.0f}" for p in sorted(rational, key=lambda p: p.asked.mean))
    if best is None:
        first = (
            f"**Answers for claim 1**: no row met claim 1 (every agent's training-return interval above the "
            f"sub-optimal demonstrations') at any number of answers tried ({tried} per run)."
        )
    else:
        first = (
            f"**Answers for claim 1**: about {best.asked.mean:.0f} answers per run suffice "
            f"({best.selector} selector, budget {best.budget or 'unlimited'}): the fewest of the rows tried "
            f"({tried} per run) whose training-return intervals all lie above the sub-optimal level "
            f"(on two halves of its seeds: {best.claim1_verdict})."
        )
    per_selector = {
        s: _fewest([p for p in rational if p.selector == s or p.budget is None])
        for s in sorted({p.selector for p in rational if p.budget is not None})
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
    n = best.asked.mean if best else max(p.asked.mean for p in rational)
    minutes = n * assumption.seconds_per_answer / 60
    what = "the answers claim 1 needs" if best else "the largest number of answers tried"
    third = (
        f"**A person's time**: at {assumption.seconds_per_answer:g} s per answer ({assumption.source}), "
        f"{what} ({n:.0f}) cost a person about {minutes:.0f} minutes per run (assumed: no person judged "
        "these runs)."
    )
    if assumption.page_seconds_per_answer is not None:
        third += (
            f" The page itself adds {1000 * assumption.page_seconds_per_answer:.0f} ms per answer "
            f"({assumption.page_source})."
        )
    return [first, second, third]


def _fmt(s: Summary) -> str:
    return "–" if s.n == 0 or math.isnan(s.mean) else f"{s.mean:.1f} ± {s.half:.1f}"


def _claim1(p: Point) -> str:
    """All seeds' claim 1, and the replication protocol's verdict with the halves' where it differs."""
    whole = "yes" if p.claim1 else "no"
    if p.claim1_verdict == whole:
        return whole
    halves = " / ".join(p.claim1_halves) if all(p.claim1_halves) else ""
    return f"{whole}: {p.claim1_verdict}" + (f" (halves {halves})" if halves else "")


def markdown(pts: Sequence[Point], assumption: Assumption, figure: Path | None, out: Path) -> list[str]:
    """The report's section: the sentences, the table of rows and the figure."""
    if not pts:
        return []
    agents = list(pts[0].final)
    lines = ["## How many answers the method needs (workload study)", "", *sentences(pts, assumption), ""]
    lines += [
        "| Row | Trainer | Budget | Selector | Seeds | Answers asked | "
        + "".join(f"Final {a} | " for a in agents)
        + "".join(f"{a}: episodes to {LEVEL_SHARE:.0%} optimal | " for a in agents)
        + "Claim 1 | Person's minutes |",
        "|---|---|---|---|---|---|" + "---|" * (2 * len(agents) + 2),
    ]
    for p in pts:
        trainer = p.judge + (f" ({p.noise})" if p.noise else "")
        reached = " | ".join("never" if p.reached[a] is None else str(p.reached[a]) for a in agents)
        finals = " | ".join(_fmt(p.final[a]) for a in agents)
        minutes = "–" if p.minutes is None else f"{p.minutes:.1f} (measured)"
        lines.append(
            f"| `{p.label}` | {trainer} | {p.budget or 'unlimited'} | {p.selector} | {p.seeds} | "
            f"{_fmt(p.asked)} | {finals} | {reached} | {_claim1(p)} | {minutes} |"
        )
    if figure is not None:
        rel = figure.relative_to(out).as_posix()
        lines += ["", f"![Answers against results]({rel})"]
    return lines + [""]
