"""The README's results table from a committed report's per-seed file, so every cell is recomputable.

``python -m magaisil.report.readme docs/results/paper`` prints the table of the paper's claims at 30 seeds
from ``seeds.csv`` beside that report (``seeds_training.csv`` where only the training returns are
committed: then the greedy cells read "not in the CSV"); tests/test_readme_tables.py checks every cell of
README.md against it. The bounds are the interval's own, rounded (:func:`.verdicts.interval`), never a
rounded mean plus or minus a rounded half-width.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path

from magaisil.cli import quiet_libraries
from magaisil.report.labels import FILTERED_BC, SIL, SIL_OPT, SIL_SUB, TASKS
from magaisil.report.rows import Row, Summary, counts, read_seed_table, summarize
from magaisil.report.runs import STARTS
from magaisil.report.verdicts import interval

# The README's rows, in its order, with its names for them.
README_ROWS = (
    (SIL, "**MAGAISIL, sub-optimal demos**"),
    (SIL_SUB, "MAGAIL, sub-optimal demos"),
    (SIL_OPT, "MAGAIL, optimal demos"),
    (FILTERED_BC, "Filtered BC (the trainer's pool, no GAIL)"),
)
AGENTS = ("leader_0", "follower_0")
ABSENT = "not in the CSV"
SEED_FILES = ("seeds.csv", "seeds_training.csv")  # the full file first; the older training-only one


def seed_file(report_dir: Path) -> Path:
    """The per-seed file of a committed report directory: ``seeds.csv``, else ``seeds_training.csv``."""
    for name in SEED_FILES:
        if (report_dir / name).is_file():
            return report_dir / name
    raise FileNotFoundError(f"{report_dir}: no {' or '.join(SEED_FILES)}")


def rows_from_seed_table(path: Path, tasks: Sequence[str] = TASKS) -> list[Row]:
    """The report's rows rebuilt from its ``seeds.csv`` (:func:`.rows.write_seed_table`): greedy returns,
    success per seed and training returns, as the report aggregated them; no learning curves (a verdict's
    "episodes until a level" reads never). A row with no greedy value of a task keeps its training
    returns and counts no evaluated seed there."""
    table = read_seed_table(path)
    labels = list(dict.fromkeys(label for label, *_ in table))
    rows = []
    for label in labels:
        final = {a: _summary(table.get((label, "", "training_return", a))) for a in AGENTS}
        final = {a: s for a, s in final.items() if s.n}
        trained = sorted({seed for (lab, task, m, _), v in table.items() if lab == label for seed in v})
        for task in tasks:
            returns = {a: _summary(table.get((label, task, "greedy_return", a))) for a in AGENTS}
            won = table.get((label, task, "greedy_success", ""), {})
            of = table.get((label, task, "greedy_episodes", ""), {})
            by_seed = {s: counts(won[s], of.get(s, 1.0)) for s in sorted(won)}
            episodes = sum(n for _, n in by_seed.values())
            starts, k = _starts(table, label, task)
            rows.append(
                Row(
                    label=label,
                    task=task,
                    seeds=max((s.n for s in returns.values()), default=0),
                    returns=returns,
                    success_rate=sum(w for w, _ in by_seed.values()) / episodes if episodes else math.nan,
                    episodes=int(round(episodes)),
                    final=final,
                    seed_ids=tuple(trained),
                    success_by_seed=by_seed,
                    starts=starts,
                    starts_k=k,
                )
            )
    return rows


def _starts(table: dict, label: str, task: str) -> tuple[dict[str, dict[str, Summary]], int]:
    """The perturbed-start test's per-seed values of one row and task, as :func:`.rows.aggregate` had them."""
    out, k = {}, 0
    for kind in STARTS:
        success = table.get((label, task, f"starts_{kind}_success", ""))
        if not success:
            continue
        out[kind] = {"success": _summary(success, (0.0, 1.0))}
        out[kind] |= {a: _summary(table.get((label, task, f"starts_{kind}_return", a))) for a in AGENTS}
        k = max(k, int(max(table.get((label, task, f"starts_{kind}_starts", ""), {0: 0}).values())))
    return out, k


def _summary(values: dict[int, float] | None, bounds: tuple[float, float] | None = None) -> Summary:
    if not values:
        return summarize([])
    seeds = sorted(values)
    return summarize([values[s] for s in seeds], seeds, bounds=bounds)


def _cell(s: Summary | None) -> str:
    return ABSENT if s is None or s.n == 0 else interval(s)


def paper_table(rows: Sequence[Row], task: str = "task1") -> list[str]:
    """The README's table of the paper's rows: greedy and training return per agent (mean [95 % interval])
    and the greedy success on each task, in percent of the seeds' episodes."""
    t = {(r.label, r.task): r for r in rows}
    lines = []
    for label, name in README_ROWS:
        row = t.get((label, task))
        if row is None:
            continue
        cells = [name]
        cells += [_cell(row.returns.get(a)) for a in AGENTS]
        cells += [_cell(row.final.get(a)) for a in AGENTS]
        rates = [t[label, x].success_rate if (label, x) in t else math.nan for x in TASKS]
        shown = ABSENT if any(math.isnan(r) for r in rates) else " / ".join(f"{100 * r:.0f}" for r in rates)
        cells.append(shown if shown == ABSENT else f"{shown} %")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def claims_table(rows: Sequence[Row]) -> list[str]:
    """The claims table under the current rules and replication protocol, from rebuilt rows (Task I)."""
    from magaisil.report.replication import load_split, replicate, table
    from magaisil.report.runs import demo_levels
    from magaisil.report.verdicts import claims

    split, levels = load_split(), demo_levels("task1")
    return table(replicate(lambda r: claims(r, levels), rows, split), split)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m magaisil.report.readme", description=__doc__.split("\n")[0]
    )
    parser.add_argument("report_dir", type=Path, help="a committed report directory, e.g. docs/results/paper")
    parser.add_argument(
        "--claims", action="store_true", help="also the claims table under the current rules, from the CSV"
    )
    args = parser.parse_args(argv)
    quiet_libraries(False, ("torchrl",))
    try:
        path = seed_file(args.report_dir)
    except FileNotFoundError as err:
        parser.error(str(err))
    rows = rows_from_seed_table(path)
    print("\n".join(paper_table(rows)))
    if args.claims:
        print("\n" + "\n".join(claims_table(rows)))


if __name__ == "__main__":
    main()
