"""magaisil.report.markdown: the report judges a sweep on the task and dynamics it trained on, names
them, prints the sweep directory as the user gave it, never the report machine's absolute
path, and says what trained its runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from report_fixtures import AGENTS

from magaisil.report.jobs import Job
from magaisil.report.markdown import judged_scope, shown_path, write_markdown
from magaisil.report.replication import Split
from magaisil.report.rows import PAPER_SCOPE, Scope, scope_levels, training_scopes
from magaisil.report.runs import Run, demo_levels


def run_trained_on(root: Path, task: str, model: str = "nomoto") -> Run:
    """A finished run whose job's saved config trained on ``task`` with dynamics ``model``."""
    job_dir = root / task / model
    (job_dir / ".hydra").mkdir(parents=True)
    (job_dir / ".hydra" / "config.yaml").write_text(
        f"task:\n  name: {task}\nenv:\n  dynamics:\n    model: {model}\n"
    )
    job = Job(overrides=(), job_dir=job_dir, algo="magaisil", demos="suboptimal", seed=0)
    flat = np.full(60, 150.0)
    return Run(job, "r0", {a: flat for a in AGENTS}, np.ones(60), np.zeros(60), 60.0, 0, 60_000)


def test_the_scope_is_what_the_jobs_trained_on(tmp_path: Path) -> None:
    task1 = demo_levels("task1")
    assert judged_scope([], task1) == (PAPER_SCOPE, task1, "")
    paper = run_trained_on(tmp_path, "task1")
    assert training_scopes([paper]) == [PAPER_SCOPE] and judged_scope([paper], task1)[1] is task1
    third = run_trained_on(tmp_path, "task3")
    scope, levels, _ = judged_scope([third], task1)
    assert scope == Scope("task3") and scope.text == "Task III" and levels == scope_levels(Scope("task3"))
    moved = run_trained_on(tmp_path, "task1", "manoeuvring")
    scope, levels, _ = judged_scope([moved], task1)
    assert scope.text == "Task I, manoeuvring dynamics" and levels != task1
    scope, levels, why = judged_scope([paper, third], task1)
    assert (scope, levels) == (None, None)
    assert why == "the sweep's runs trained on Task I and Task III: report each training task's sweep alone"


def test_a_task_iii_sweeps_report_names_task_iii(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The levels section and the claims' heading are Task III's; no line compares with Task I's demos."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "report").mkdir()
    third = run_trained_on(tmp_path / "sweep", "task3")
    path = write_markdown(
        tmp_path / "report" / "report.md",
        sweep_dir=(tmp_path / "outputs" / "sweeps" / "paper").resolve(),
        runs=[third],
        missing=[],
        rows=[],
        levels=demo_levels("task1"),
        eval_episodes=1,
        curves=[],
        task_figures={},
        report_s=1.0,
        split=Split(),
    )
    text = path.read_text()
    levels = scope_levels(Scope("task3"))
    assert "## Demonstration levels (Task III)" in text and "(Task I)" not in text
    assert (
        f"| suboptimal | {levels['suboptimal']['leader']:.1f} | {levels['suboptimal']['follower']:.1f} |"
        in text
    )
    assert "## The paper's claims, for the faithful method (Task III)" in text
    assert "no evaluated run of MAGAISIL, sub-optimal demos on Task III" in text
    # the sweep directory relative to where the report ran, not the machine's absolute path
    assert "Sweep `outputs/sweeps/paper`," in text and str(tmp_path) not in text.split("## Results")[0]


def test_the_sweep_directory_is_printed_as_given(tmp_path: Path) -> None:
    assert shown_path(Path("outputs/sweeps/paper")) == "outputs/sweeps/paper"
    assert shown_path(tmp_path / "outputs" / "sweeps" / "paper", cwd=tmp_path) == "outputs/sweeps/paper"
    elsewhere = tmp_path / "elsewhere"
    assert shown_path(elsewhere, cwd=tmp_path / "repo") == elsewhere.as_posix()  # not below: as given


def test_the_report_says_what_trained_its_runs() -> None:
    from types import SimpleNamespace

    from magaisil.report.markdown import training_environment

    avx2 = {"torch": "2.13.0", "cpu_capability": "AVX2"}
    runs = [
        SimpleNamespace(environment=avx2),
        SimpleNamespace(environment=avx2),
        SimpleNamespace(environment={}),
    ]
    assert training_environment(runs) == "torch 2.13.0, cpu_capability AVX2 (2 runs); not recorded (1 runs)"
