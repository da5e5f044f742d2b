"""The README's commands as a newcomer runs them, in a temporary copy of the repository, in order:
``make train`` (tiny), ``make train TRAIN_ARGS=resume=...`` on the finished run, the transfer test and a
recording. The whole pass, every everyday command, is ``python benchmarks/newcomer.py`` (minutes); this runs
its steps marked ``suite``, and checks that its steps are the README's everyday commands, in order."""

from __future__ import annotations

import importlib.util
import shutil
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def newcomer():
    spec = importlib.util.spec_from_file_location("newcomer", REPO / "benchmarks" / "newcomer.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_the_readmes_first_commands_work_in_order(tmp_path: Path, empty_db: Path) -> None:
    nc = newcomer()
    root = nc.copy_repo(tmp_path)
    assert (root / "Makefile").is_file() and (root / "datasets" / "task1_suboptimal.pt").is_file()
    assert not (root / "outputs" / "runs").exists()  # nothing of this checkout's runs came along
    shutil.copy(empty_db, root / "outputs" / "mlflow.db")  # the schema (~10 s to create) is all it holds
    steps = [s for s in nc.STEPS if s.suite]
    assert [s.cmd.split()[:3] for s in steps] == [
        ["make", "-s", "train"],
        ["make", "-s", "train"],
        ["$PY", "-m", "magaisil.evaluate"],
        ["$PY", "-m", "magaisil.demos"],
    ]
    evals = root / "outputs" / "runs" / "main" / "eval"
    outputs, files = [], {}
    for step in steps:
        result = nc.run_step(step, root)
        assert result.ok, f"{step.cmd}: rc {result.rc}, first line {result.first!r}\n{result.output[-3000:]}"
        outputs.append(result.output)
        if not files:  # after make train: its evaluations of Tasks I-III
            files = {p: p.stat().st_mtime_ns for p in evals.rglob("*")}
            assert sorted(p.name for p in evals.iterdir()) == ["task1", "task2", "task3"]
    # the resume of the finished run and the transfer test printed the evaluations as current, rerunning none
    current = "current: the evaluation in outputs/runs/main/eval/{} is of this checkpoint"
    for task in ("task1", "task2", "task3"):
        assert outputs[1].count(current.format(task)) == 1, outputs[1]
    assert current.format("task2") in outputs[2]
    assert {p: p.stat().st_mtime_ns for p in evals.rglob("*")} == files
    assert (root / "my.pt").is_file() and not (root / "outputs" / "datasets").exists()  # out= as asked


def test_the_steps_are_the_readmes_everyday_commands_in_order(tmp_path: Path) -> None:
    nc = newcomer()
    commands = nc.readme_commands()
    assert len(commands) == 10 and commands[-2:] == ["make benchmark", "make report"]  # `a; b`: two
    assert commands[2].endswith("seed=0,1,2 \"run_dir='\\${hydra:runtime.output_dir}'\"")  # continued line
    assert nc.uncovered(commands) == []
    assert nc.uncovered([c for c in commands if "seeds=" not in c]) == [f"step: {commands[3]}"]
    assert nc.uncovered([*commands, "make lint"]) == ["README: make lint"]
    swapped = [commands[1], commands[0], *commands[2:]]
    assert nc.uncovered(swapped)[0].startswith("order: the README has")
    block = "## Everyday commands\n\n```bash\nmake a   # one\nmake b; \\\n  make c  # two\n```\n"
    (tmp_path / "README.md").write_text(block)
    assert nc.readme_commands(tmp_path / "README.md") == ["make a", "make b", "make c"]
