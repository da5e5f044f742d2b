"""Every cell of the results table of the paper's claims at 30 seeds, in README.md and docs/studies.md,
recomputed from the per-seed file of the report it quotes (docs/results/paper/), and a changed cell fails.

The committed paper report has per-seed training returns only (``seeds_training.csv``); until its sweep is
rerun with the report that writes every per-seed value to ``seeds.csv``, the greedy and success cells are
checked against the committed report.md's own numbers (its robust-aggregate table's mean [interval] and
its results table's success), which that report's code printed from the per-seed values.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from magaisil.report.labels import FILTERED_BC, SIL, SIL_OPT, SIL_SUB, TASK_LABELS, TASKS, title
from magaisil.report.readme import ABSENT, paper_table, rows_from_seed_table, seed_file

REPO = Path(__file__).resolve().parents[1]
REPORT = REPO / "docs" / "results" / "paper"
HEAD = "| Row, 30 seeds, 1000 episodes |"
NAMES = (
    ("MAGAISIL, sub-optimal demos", SIL),
    ("MAGAIL, sub-optimal demos", SIL_SUB),
    ("MAGAIL, optimal demos", SIL_OPT),
    ("Filtered BC (the trainer's pool", FILTERED_BC),
)
COLUMNS = ("greedy leader", "greedy follower", "training leader", "training follower", "greedy success")
QUOTING = ("README.md", "docs/studies.md")


def cells(line: str) -> list[str]:
    return [c.strip().strip("*").strip() for c in line.strip().strip("|").split("|")]


def quoted(doc: str) -> dict[str, list[str]]:
    """label -> the five cells of the table under the 30-seed header in ``doc``."""
    lines = (REPO / doc).read_text(encoding="utf-8").splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(HEAD))
    out = {}
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        name, *rest = cells(line)
        label = next(lab for prefix, lab in NAMES if name.startswith(prefix))
        out[label] = rest
    return out


def committed_report_cells() -> dict[str, list[str]]:
    """label -> the five cells as the committed report.md printed them (greedy mean [interval] from its
    robust-aggregate table, training likewise, success per task from its results table)."""
    text = (REPORT / "report.md").read_text(encoding="utf-8")
    out = {}
    for _, label in NAMES:
        robust = next(
            cells(line)
            for line in text.splitlines()
            if line.startswith(f"| {title(label)} | ") and re.match(r"\| [^|]+ \| \d+ \| ", line)
        )
        # Row, Seeds, then per agent: greedy IQM, greedy mean, training IQM, training mean
        leader, follower = robust[2:6], robust[6:10]
        rates = []
        for task in TASKS:
            row = next(
                cells(line)
                for line in text.splitlines()
                if line.startswith(f"| {title(label)} | `{label}` | {TASK_LABELS[task]} | ")
            )
            rates.append(row[6].split("%")[0])
        out[label] = [leader[1], follower[1], leader[3], follower[3], " / ".join(rates) + " %"]
    return out


@pytest.fixture(scope="module")
def expected() -> dict[str, list[str]]:
    """label -> the five cells recomputed from the per-seed file; the report's own where it lacks them."""
    table = paper_table(rows_from_seed_table(seed_file(REPORT)))
    fallback = committed_report_cells()
    out = {}
    for line, (_, label) in zip(table, NAMES):
        mine = cells(line)[1:]
        out[label] = [f if c == ABSENT else c for c, f in zip(mine, fallback[label])]
        for c, f in zip(mine, fallback[label]):
            assert c == ABSENT or c == f, f"{label}: {c} from the CSV, {f} in report.md"
    return out


def test_the_training_cells_come_from_the_committed_csv() -> None:
    """The training columns are recomputed from the CSV, not copied from report.md (the check is real)."""
    table = paper_table(rows_from_seed_table(seed_file(REPORT)))
    assert [cells(line)[3] for line in table] == [
        "166.6 [163.9, 169.3]",
        "129.9 [124.0, 135.7]",
        "168.9 [168.2, 169.5]",
        "180.6 [180.5, 180.8]",
    ]


@pytest.mark.parametrize("column", range(len(COLUMNS)), ids=COLUMNS)
@pytest.mark.parametrize("label", [label for _, label in NAMES])
@pytest.mark.parametrize("doc", QUOTING)
def test_each_cell_is_the_reports(doc: str, label: str, column: int, expected: dict[str, list[str]]) -> None:
    assert quoted(doc)[label][column] == expected[label][column]
