"""The replication protocol: a verdict is *decided* only where two disjoint halves of the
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

Held-out seeds (``held_out`` with ``how: halves`` or ``parity``): a preset names them
before anything runs, never the tuning seed. The claims are then judged on the main seeds (the others),
on the main seeds' two halves (the protocol above) and, apart, on the held-out seeds alone; the report
says where the held-out verdict differs from the main one. A sweep that ran none of them is judged as
before.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import yaml

from magaisil.report.rows import Row, Summary, summarize
from magaisil.report.verdicts import NEEDS, NOT_JUDGED, Verdict

CONF = Path(__file__).resolve().parents[2] / "conf" / "report" / "replication.yaml"
HOW = ("halves", "parity", "held_out")
MIN_HALF = 2  # seeds per half: an interval needs two
UNDECIDED = ("inconclusive", "no measurable difference", NOT_JUDGED, NEEDS)
FRAGILE = "fragile"
UNREPLICATED = "unreplicated"


@dataclass(frozen=True)
class Split:
    """How the seeds are halved. ``halves``: the first and the second half of the sorted seeds (the seeds
    run first against the fresh ones, as a reviewer's rerun on new seeds); ``parity``: even against odd
    seeds; ``held_out``: the seeds named in ``held_out`` (chosen before the run, never used for tuning)
    against the rest, the discovery set. With ``halves`` or ``parity``, ``held_out`` names seeds kept out
    of the main sample and judged apart (:func:`main_and_held`). ``tuning``: the seeds the settings were
    tuned on, which can never be held out."""

    how: str = "halves"
    held_out: tuple[int, ...] = ()
    tuning: tuple[int, ...] = (0,)

    def __post_init__(self) -> None:
        if self.how not in HOW:
            raise ValueError(f"replication.how must be one of {', '.join(HOW)}, got {self.how!r}")
        if self.how == "held_out" and not self.held_out:
            raise ValueError("replication.held_out: how=held_out needs a list of seeds, got none")
        if len(set(self.held_out)) != len(self.held_out):
            raise ValueError(f"replication.held_out: seeds repeat in {list(self.held_out)}")
        tuned = sorted(set(self.held_out) & set(self.tuning))
        if tuned:
            raise ValueError(
                f"replication.held_out: {tuned} tuned the settings (tuning_seeds): never held out"
            )

    @property
    def text(self) -> str:
        held = f"; held-out seeds {_seeds(self.held_out)} judged apart" if self.held_out else ""
        return {
            "halves": f"the first and the second half of the sorted main seeds{held}",
            "parity": f"even and odd main seeds{held}",
            "held_out": f"the discovery seeds and the held-out seeds {list(self.held_out)}",
        }[self.how]


def load_split(path: Path = CONF) -> Split:
    """The report's :class:`Split` from ``conf/report/replication.yaml`` (a preset may name its own)."""
    cfg = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    unknown = set(cfg) - {"how", "held_out", "tuning_seeds"}
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {sorted(unknown)}; allowed: how, held_out, tuning_seeds")
    lists = {"held_out": cfg.get("held_out") or (), "tuning_seeds": cfg.get("tuning_seeds", [0]) or ()}
    for key, seeds in lists.items():
        if not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
            raise ValueError(f"{path}: {key} must be a list of integer seeds, got {seeds!r}")
    return Split(str(cfg.get("how", "halves")), tuple(lists["held_out"]), tuple(lists["tuning_seeds"]))


def main_and_held(seeds: Iterable[int], split: Split) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(the main seeds, the held-out seeds judged apart) of ``seeds``: with ``how: held_out`` the held-out
    seeds are a half of the protocol instead, so none are apart."""
    ordered = sorted(set(int(s) for s in seeds))
    if split.how == "held_out":
        return tuple(ordered), ()
    held = set(split.held_out)
    return tuple(s for s in ordered if s not in held), tuple(s for s in ordered if s in held)


def split_seeds(seeds: Iterable[int], split: Split) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The two disjoint halves (A, B) of the main ``seeds`` (held-out ones judged apart are left out);
    held-out seeds the sweep did not run are left out."""
    ordered = list(main_and_held(seeds, split)[0])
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
    if NOT_JUDGED in (a, b) or NEEDS in (a, b):
        return f"{whole} ({UNREPLICATED})"
    return whole if a == b == whole else FRAGILE


@dataclass
class Replicated:
    """A verdict on all (main) seeds, on each half, the protocol's verdict from the three, and the verdict
    of the held-out seeds judged apart (None: the sweep ran none)."""

    whole: Verdict
    halves: tuple[Verdict, Verdict]
    seeds: tuple[tuple[int, ...], tuple[int, ...]]
    verdict: str
    held: Verdict | None = None
    held_seeds: tuple[int, ...] = ()

    @property
    def disagreement(self) -> str:
        """Where the held-out seeds' verdict differs from the main seeds' ("": they agree, or none ran)."""
        if self.held is None or self.held.verdict == self.whole.verdict:
            return ""
        return (
            f"held-out seeds {_seeds(self.held_seeds)}: {self.held.verdict}, main seeds: {self.whole.verdict}"
        )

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
        held = "" if self.held is None else f"; held-out seeds {_seeds(self.held_seeds)}: {self.held.verdict}"
        disagree = f" **They disagree**: {self.disagreement}." if self.disagreement else ""
        lines = [
            f"- **{w.title}** {'; '.join(w.evidence)}.{how} {self.scope}: {w.verdict}; {halves}{held}. "
            f"Verdict: **{self.verdict}**.{disagree}"
        ]
        named = [(f"Half {n}", h, s) for n, h, s in zip("AB", self.halves, self.seeds)]
        if self.held is not None:
            named.append(("Held-out", self.held, self.held_seeds))
        for name, half, seeds in named:
            numbers = "; ".join(half.checks or half.evidence)
            lines.append(f"  - {name} (seeds {_seeds(seeds)}): {numbers}.")
        return "\n".join(lines)

    @property
    def scope(self) -> str:
        """The seeds the whole verdict rests on: all, or the main ones beside held-out ones."""
        return "All seeds" if self.held is None else "Main seeds"

    def cells(self) -> list[str]:
        """The claims table's cells: the claim, all seeds', half A's and half B's numbers, the verdict."""
        name = self.whole.title.split(":")[0]
        out = [name]
        for v in (self.whole, *self.halves, *([self.held] if self.held is not None else [])):
            numbers = "; ".join(v.checks) if v.checks else "; ".join(v.evidence)
            out.append(f"{v.verdict}: {numbers}".replace("|", "/"))
        disagree = f" (held-out disagrees: {self.held.verdict})" if self.disagreement and self.held else ""
        return [*out, f"**{self.verdict}**{disagree}"]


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
    """``judge`` (e.g. ``lambda r: claims(r, levels)``) on all the rows' main seeds, on each half of them
    and on the held-out seeds apart (when the sweep ran any)."""
    seeds = sorted({i for r in rows if r.seeds > 0 for i in row_seeds(r)})
    main, held = main_and_held(seeds, split)
    a, b = split_seeds(seeds, split)
    whole = judge([subset_row(r, main) for r in rows] if held else rows)
    if min(len(a), len(b)) < MIN_HALF:
        empty = Verdict("", NOT_JUDGED, [f"a half needs {MIN_HALF} seeds; {len(a)} and {len(b)} here"])
        halves = [[empty] * len(whole)] * 2
    else:
        halves = [judge([subset_row(r, s) for r in rows]) for s in (a, b)]
    apart = judge([subset_row(r, held) for r in rows]) if held else [None] * len(whole)
    return [
        Replicated(w, (x, y), (a, b), decide(w.verdict, x.verdict, y.verdict), h, held)
        for w, x, y, h in zip(whole, *halves, apart)
    ]


def table(found: Sequence[Replicated], split: Split) -> list[str]:
    """The claims table: per claim the whole set's, each half's numbers and verdicts, and the verdict."""
    if not found:
        return []
    (a, b), first = found[0].seeds, found[0]
    held = [f"Held-out (seeds {_seeds(first.held_seeds)})"] if first.held is not None else []
    head = [
        "Claim",
        first.scope,
        f"Half A (seeds {_seeds(a)})",
        f"Half B (seeds {_seeds(b)})",
        *held,
        "Verdict",
    ]
    apart = (
        " The held-out seeds are judged apart; where their verdict differs from the main seeds' the verdict "
        "cell says so."
        if held
        else ""
    )
    lines = [
        f"Halves: {split.text}. A verdict is decided where both halves reach it too, else *{FRAGILE}*."
        + apart,
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    return lines + ["| " + " | ".join(r.cells()) + " |" for r in found]
