"""A scripted person at the console judge: how many offers they answer, and how many are lost, at a fixed
think time per prompt. ``python benchmarks/console_pacing.py`` (prints its table, asserts nothing).

Each row trains ``python -m magaisil.train trainer=console trainer.offer_failed=true`` (``--episodes``,
``--num-envs``; every other value the default) in a subprocess whose stdin and stdout are pipes on this
machine. The scripted person reads what the console prints and answers ``a`` to each question
``--think`` seconds after it appeared, one question at a time, as a person at the terminal does. The
counts come from the run's ``decisions.jsonl`` (one line per trajectory): *answered* (source
``console``), *dropped* (the queue was full), *timed out*, *closed* (still waiting when training ended)
and *unseen* (never asked). Runs and their MLflow store go to a temporary directory (``--work`` keeps
them; ``--csv`` appends each row to a file). Training's speed, and so every count but the paced rows'
drops, depends on the machine and its load.
"""

from __future__ import annotations

import argparse
import csv
import re
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

from magaisil.judges.records import DecisionLog

ROOT = Path(__file__).resolve().parents[1]
QUESTION = re.compile(r"\[trainer\] accept \S+ of episode \d+\? ")
COLUMNS = ("console", "dropped", "timeout", "closed", "unseen")


class ScriptedPerson:
    """Answers every question ``think`` seconds after it is printed; reads the console's lines from
    ``out`` and types into ``into``. One question is on screen at a time, so answers never overlap."""

    def __init__(self, think: float, out, into) -> None:
        self.think, self.out, self.into = think, out, into
        self.questions: list[float] = []  # when each question appeared (monotonic)
        self.lines: list[str] = []
        self._due: list[float] = []
        self._cv = threading.Condition()
        self._done = False

    def read(self) -> None:
        for line in iter(self.out.readline, ""):
            self.lines.append(line)
            if QUESTION.search(line):
                with self._cv:
                    now = time.monotonic()
                    self.questions.append(now)
                    self._due.append(now + self.think)
                    self._cv.notify()
        with self._cv:
            self._done = True
            self._cv.notify()

    def answer(self) -> None:
        while True:
            with self._cv:
                while not self._due and not self._done:
                    self._cv.wait()
                if not self._due:
                    return
                due = self._due.pop(0)
            time.sleep(max(0.0, due - time.monotonic()))
            try:
                self.into.write("a\n")
                self.into.flush()
            except (BrokenPipeError, ValueError):  # training ended while the person was thinking
                return


def run(think: float, overrides: list[str], work: Path, name: str) -> dict[str, float]:
    """One training run with a scripted person; its decision counts and its wall time."""
    run_dir = work / name
    cmd = [
        sys.executable,
        "-m",
        "magaisil.train",
        "trainer=console",
        "trainer.offer_failed=true",
        "progress=false",
        f"run_dir={run_dir}",
        f"mlflow.tracking_uri=sqlite:///{work}/mlflow.db",
        *overrides,
    ]
    t0 = time.monotonic()
    proc = subprocess.Popen(
        cmd,
        cwd=ROOT,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        bufsize=1,
    )
    person = ScriptedPerson(think, proc.stdout, proc.stdin)
    threads = [threading.Thread(target=f, daemon=True) for f in (person.read, person.answer)]
    for t in threads:
        t.start()
    rc = proc.wait()
    wall = time.monotonic() - t0
    threads[0].join()
    if rc != 0:
        sys.exit(f"{name}: training exited {rc}:\n{''.join(person.lines[-30:])}")
    counts = Counter(d.source for d in DecisionLog(run_dir / "decisions.jsonl").read())
    return {c: counts[c] for c in COLUMNS} | {"wall_s": wall}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--think", type=float, nargs="+", default=[0.0, 1.0, 4.0], help="seconds per prompt")
    p.add_argument(
        "--on-full", nargs="+", default=["default"], help="trainer.on_full values ('default': the config's)"
    )
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--work", type=Path, default=None, help="keep the runs here (default: a temporary dir)")
    p.add_argument("--csv", type=Path, default=None, help="append each row to this CSV file")
    p.add_argument("overrides", nargs="*", help="more training overrides, e.g. trainer.max_pending=8")
    args = p.parse_args()
    with tempfile.TemporaryDirectory(prefix="console_pacing_") as tmp:
        work = (args.work or Path(tmp)).resolve()
        work.mkdir(parents=True, exist_ok=True)
        print(f"episodes={args.episodes} num_envs={args.num_envs} {' '.join(args.overrides)}")
        print(f"{'on_full':<12} {'think_s':>7} " + " ".join(f"{c:>8}" for c in COLUMNS) + f" {'wall_s':>7}")
        for on_full in args.on_full:
            for think in args.think:
                extra = [] if on_full == "default" else [f"trainer.on_full={on_full}"]
                name = f"{on_full}-think{think:g}"
                row = run(
                    think,
                    [f"episodes={args.episodes}", f"num_envs={args.num_envs}", *extra, *args.overrides],
                    work,
                    name,
                )
                cells = " ".join(f"{row[c]:>8d}" for c in COLUMNS)
                print(f"{on_full:<12} {think:>7g} {cells} {row['wall_s']:>7.1f}", flush=True)
                if args.csv is not None:
                    write_row(args.csv, {"on_full": on_full, "think_s": think} | row)


def write_row(path: Path, row: dict[str, float | str]) -> None:
    """Append ``row`` to the CSV at ``path`` (with a header when the file is new)."""
    new = not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(row))
        if new:
            writer.writeheader()
        writer.writerow(row | {"wall_s": round(float(row["wall_s"]), 1)})


if __name__ == "__main__":
    main()
