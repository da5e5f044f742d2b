"""The workload study's section of report.md (:mod:`.workload`'s rows): its sentences, the table of rows with
the learned judge's columns where a row has one, and the figure."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from magaisil.report.rows import Summary
from magaisil.report.workload import LEVEL_SHARE, Assumption, Point, near_unlimited, sentences


def _fmt(s: Summary) -> str:
    return "–" if s.n == 0 or math.isnan(s.mean) else f"{s.mean:.1f} ± {s.half:.1f}"


def _claim1(p: Point) -> str:
    """All seeds' claim 1, and the replication protocol's verdict with the halves' where it differs."""
    whole = p.claim1_whole
    if p.claim1_verdict == whole:
        return whole
    halves = " / ".join(p.claim1_halves) if all(p.claim1_halves) else ""
    return f"{whole}: {p.claim1_verdict}" + (f" (halves {halves})" if halves else "")


def _share(s: Summary) -> str:
    return "–" if s.n == 0 or math.isnan(s.mean) else f"{s.mean:.2f} ± {s.half:.2f}"


def _learned(p: Point) -> str:
    """The learned judge's columns of a row: which one, its decisions, agreement and precision."""
    if not p.learned:
        return "– | – | – | – | "
    stopped = f" (stopped deciding in {p.stopped} of {p.seeds} seeds)" if p.stopped else ""
    return f"{p.learned} | {_fmt(p.decisions)} | {_share(p.agreement)}{stopped} | {_share(p.precision)} | "


def markdown(pts: Sequence[Point], assumption: Assumption, figure: Path | None, out: Path) -> list[str]:
    """The report's section: the sentences, the table of rows (with the learned judge's columns where a row
    has one) and the figure."""
    if not pts:
        return []
    agents = list(pts[0].final)
    learned = any(p.learned for p in pts)
    near = near_unlimited(pts)
    lines = ["## How many answers the method needs (workload study)", "", *sentences(pts, assumption)]
    lines += [near, ""] if near else [""]
    lines += [
        "| Row | Trainer | Budget | Selector | Seeds | Answers asked | "
        + (
            "Learned judge | Its decisions | Agreement with the trainer | Precision of its accepts | "
            if learned
            else ""
        )
        + "".join(f"Final {a} | " for a in agents)
        + "".join(f"{a}: episodes to {LEVEL_SHARE:.0%} optimal | " for a in agents)
        + "Claim 1 | Person's minutes |",
        "|---|---|---|---|---|---|" + "---|" * (2 * len(agents) + 2 + 4 * learned),
    ]
    for p in pts:
        trainer = p.judge + (f" ({p.noise})" if p.noise else "")
        reached = " | ".join("never" if p.reached[a] is None else str(p.reached[a]) for a in agents)
        finals = " | ".join(_fmt(p.final[a]) for a in agents)
        minutes = "–" if p.minutes is None else f"{p.minutes:.1f} (measured)"
        lines.append(
            f"| `{p.label}` | {trainer} | {p.budget or 'unlimited'} | {p.selector} | {p.seeds} | "
            f"{_fmt(p.asked)} | {_learned(p) if learned else ''}{finals} | {reached} | {_claim1(p)} | "
            f"{minutes} |"
        )
    if learned:
        lines += [
            "",
            "The learned judge's columns, mean ± 95 % half-width over seeds (`judge/learned_*`, last value): "
            "the offers it decided itself, its agreement with the trainer on the audited ones (a share of "
            "its decisions also put to the trainer, `trainer.learned.audit_fraction`) and the share of its "
            "audited accepts the trainer accepted too.",
        ]
    if figure is not None:
        rel = figure.relative_to(out).as_posix()
        lines += ["", f"![Answers against results]({rel})"]
    return lines + [""]
