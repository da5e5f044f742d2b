"""The replication protocol (issue 24, point 2): a verdict is *decided* only where two disjoint halves of the
seeds, judged alone, reach it too.

A 95 % interval from ten seeds is a statement about those ten seeds: three of five verdicts of the committed
paper report changed on ten fresh seeds. So each verdict is computed on the whole seed set and on two
disjoint halves of it (:class:`Split`: the first and second half of the sorted seeds, the seeds' parity, or
held-out seeds a preset names before the run). A decisive verdict (yes / no, helps / hurts, mixed) stands
only where both halves give the same one; otherwise it is **fragile**, and the report shows both halves'
numbers. An undecided whole (inconclusive, no measurable difference, not judged) stays what it is: the
halves, with fewer seeds each, cannot decide what all of them leave open. With fewer than
:data:`MIN_HALF` seeds in a half (or a row absent from one) nothing can be replicated, and the verdict says
*unreplicated*.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import yaml

from magaisil.report.rows import Row, Summary, summarize
from magaisil.report.verdicts import NOT_JUDGED, Verdict

CONF = Path(__file__).resolve().parents[2] / "conf" / "report" / "replication.yaml"
HOW = ("halves", "parity", "held_out")
MIN_HALF = 2  # seeds per half: an interval needs two
UNDECIDED = ("inconclusive", "no measurable difference", NOT_JUDGED)
FRAGILE = "fragile"
UNREPLICATED = "unreplicated"


@dataclass(frozen=True)
class Split:
    """How the seeds are halved. ``halves``: the first and the second half of the sorted seeds (the seeds
    run first against the fresh ones, as a reviewer's rerun on new seeds); ``parity``: even against odd
    seeds; ``held_out``: the seeds named in ``held_out`` (chosen before the run, never used for tuning)
    against the rest, the discovery set."""

    how: str = "halves"
    held_out: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if self.how not in HOW:
            raise ValueError(f"replication.how must be one of {', '.join(HOW)}, got {self.how!r}")
        if (self.how == "held_out") != bool(self.held_out):
            raise ValueError(
                "replication.held_out: a list of seeds with how=held_out (and only then), "
                f"got how={self.how!r}, held_out={list(self.held_out)}"
            )
        if len(set(self.held_out)) != len(self.held_out):
            raise ValueError(f"replication.held_out: seeds repeat in {list(self.held_out)}")

    @property
    def text(self) -> str:
        return {
            "halves": "the first and the second half of the sorted seeds",
            "parity": "even and odd seeds",
            "held_out": f"the discovery seeds and the held-out seeds {list(self.held_out)}",
        }[self.how]


def load_split(path: Path = CONF) -> Split:
    """The report's :class:`Split` from ``conf/report/replication.yaml`` (a preset may name its own)."""
    cfg = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    unknown = set(cfg) - {"how", "held_out"}
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {sorted(unknown)}; allowed: how, held_out")
    held = cfg.get("held_out") or ()
    if not all(isinstance(s, int) and not isinstance(s, bool) for s in held):
        raise ValueError(f"{path}: held_out must be a list of integer seeds, got {held!r}")
    return Split(str(cfg.get("how", "halves")), tuple(held))


def split_seeds(seeds: Iterable[int], split: Split) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The two disjoint halves (A, B) of ``seeds``; held-out seeds the sweep did not run are left out."""
    ordered = sorted(set(int(s) for s in seeds))
    if split.how == "halves":
        cut = len(ordered) // 2
        return tuple(ordered[:cut]), tuple(ordered[cut:])
    if split.how == "parity":
        return tuple(s for s in ordered if s % 2 == 0), tuple(s for s in ordered if s % 2)
    held = set(split.held_out)
    return tuple(s for s in ordered if s not in held), tuple(s for s in ordered if s in held)


def row_seeds(row: Row) -> tuple[int, ...]:
    return row.seed_ids or tuple(range(len(next(iter(row.curves.values()), ())) or row.seeds))


def restrict(s: Summary, seeds: Iterable[int]) -> Summary:
    """The summary of the values of ``seeds`` alone (a summary without seed ids: seeds 0..n-1)."""
    keep = set(seeds)
    ids = s.seeds or tuple(range(s.n))
    pairs = [(v, i) for v, i in zip(s.values, ids) if i in keep]
    return summarize([v for v, _ in pairs], [i for _, i in pairs])


def subset_row(row: Row, seeds: Iterable[int]) -> Row:
    """The row as its runs of ``seeds`` alone would give it: returns, training returns, curves, greedy
    success (per seed; a row without per-seed success keeps its whole rate). Termination reasons stay the
    whole row's (no verdict reads them)."""
    keep = set(seeds)
    ids = row_seeds(row)
    index = [k for k, i in enumerate(ids) if i in keep]
    returns = {a: restrict(s, keep) for a, s in row.returns.items()}
    evaluated = max((s.n for s in returns.values()), default=0)
    rate, episodes = row.success_rate, row.episodes
    if row.success_by_seed:
        won = [row.success_by_seed[i] for i in row.success_by_seed if i in keep]
        episodes = sum(n for _, n in won)
        rate = sum(w for w, _ in won) / episodes if episodes else float("nan")
    return replace(
        row,
        seeds=evaluated,
        returns=returns,
        success_rate=rate,
        episodes=episodes,
        final={a: restrict(s, keep) for a, s in row.final.items()},
        curves={a: c[index] for a, c in row.curves.items()},
        wall_s=restrict(row.wall_s, keep),
        seed_ids=tuple(ids[k] for k in index),
        success_by_seed={i: v for i, v in row.success_by_seed.items() if i in keep},
    )


def decide(whole: str, a: str, b: str) -> str:
    """The protocol's verdict from the whole set's and the two halves' (see the module docstring)."""
    if whole in UNDECIDED:
        return whole
    if NOT_JUDGED in (a, b):
        return f"{whole} ({UNREPLICATED})"
    return whole if a == b == whole else FRAGILE


@dataclass
class Replicated:
    """A verdict on all seeds, on each half, and the protocol's verdict from the three."""

    whole: Verdict
    halves: tuple[Verdict, Verdict]
    seeds: tuple[tuple[int, ...], tuple[int, ...]]
    verdict: str

    def line(self) -> str:
        """The whole set's evidence and the three verdicts, then each half's decisive numbers below it."""
        w = self.whole
        if w.verdict == NOT_JUDGED:
            return w.line()
        how = f" Rule: {w.rule}; {w.seeds}." if w.rule else ""
        halves = "; ".join(
            f"half {name} (seeds {_seeds(seeds)}): {half.verdict}"
            for name, half, seeds in zip("AB", self.halves, self.seeds)
        )
        lines = [
            f"- **{w.title}** {'; '.join(w.evidence)}.{how} All seeds: {w.verdict}; {halves}. "
            f"Verdict: **{self.verdict}**."
        ]
        for name, half, seeds in zip("AB", self.halves, self.seeds):
            numbers = "; ".join(half.checks or half.evidence)
            lines.append(f"  - Half {name} (seeds {_seeds(seeds)}): {numbers}.")
        return "\n".join(lines)

    def cells(self) -> list[str]:
        """The claims table's cells: the claim, all seeds', half A's and half B's numbers, the verdict."""
        name = self.whole.title.split(":")[0]
        out = [name]
        for v in (self.whole, *self.halves):
            numbers = "; ".join(v.checks) if v.checks else "; ".join(v.evidence)
            out.append(f"{v.verdict}: {numbers}".replace("|", "/"))
        return [*out, f"**{self.verdict}**"]


def _seeds(seeds: Sequence[int]) -> str:
    """Seeds as ranges: 0-4, 7."""
    if not seeds:
        return "none"
    out, start, prev = [], seeds[0], seeds[0]
    for s in (*seeds[1:], None):
        if s is not None and s == prev + 1:
            prev = s
            continue
        out.append(f"{start}-{prev}" if prev > start else str(start))
        if s is not None:
            start = prev = s
    return ", ".join(out)


def replicate(
    judge: Callable[[Sequence[Row]], list[Verdict]], rows: Sequence[Row], split: Split = Split()
) -> list[Replicated]:
    """``judge`` (e.g. ``lambda r: claims(r, levels)``) on all the rows' seeds and on each half of them."""
    seeds = sorted({i for r in rows if r.seeds > 0 for i in row_seeds(r)})
    a, b = split_seeds(seeds, split)
    whole = judge(rows)
    if min(len(a), len(b)) < MIN_HALF:
        empty = Verdict("", NOT_JUDGED, [f"a half needs {MIN_HALF} seeds; {len(a)} and {len(b)} here"])
        halves = [[empty] * len(whole)] * 2
    else:
        halves = [judge([subset_row(r, s) for r in rows]) for s in (a, b)]
    return [
        Replicated(w, (x, y), (a, b), decide(w.verdict, x.verdict, y.verdict))
        for w, x, y in zip(whole, *halves)
    ]


def table(found: Sequence[Replicated], split: Split) -> list[str]:
    """The claims table: per claim the whole set's, each half's numbers and verdicts, and the verdict."""
    if not found:
        return []
    (a, b) = found[0].seeds
    head = [
        "Claim",
        "All seeds",
        f"Half A (seeds {_seeds(a)})",
        f"Half B (seeds {_seeds(b)})",
        "Verdict",
    ]
    lines = [
        f"Halves: {split.text}. A verdict is decided where both halves reach it too, else *{FRAGILE}*.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    return lines + ["| " + " | ".join(r.cells()) + " |" for r in found]
