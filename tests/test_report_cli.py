"""magaisil.report.cli: the report of a tiny sweep trained for real (every figure, row and claim; missing
and failed runs listed) and the latest sweep as the default."""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient
from report_fixtures import PNG, ROW, TASK_FIGURES

from magaisil.report import demo_levels, main, report

TASK_NAMES = ("Task I", "Task II", "Task III")
pytestmark = pytest.mark.usefixtures("percentile_intervals")  # rliable's percentile interval (conftest.py)


@pytest.fixture(scope="module")
def report_md(paper_sweep: Path) -> Path:
    out = str(paper_sweep / "report")
    path = main([str(paper_sweep / "sweep"), "--eval-episodes", "1", "--starts", "2", "--out", out])
    assert path == paper_sweep / "report" / "report.md"
    return path


def test_report_writes_every_figure_and_row(paper_sweep: Path, report_md: Path) -> None:
    out = report_md.parent
    figures = [out / f"learning_curve_paper_{g}.png" for g in ("leader", "follower")]
    figures += [out / t / f for t in ("task1", "task2", "task3") for f in TASK_FIGURES]
    for path in figures:
        assert path.read_bytes()[:8] == PNG, path
    text = report_md.read_text()
    rows = ROW.findall(text)
    assert sorted(rows) == sorted(
        (a, t, "2")
        for a in ("magaisil-suboptimal", "magail-optimal")
        for t in ("Task I", "Task II", "Task III")
    )
    assert "| MAGAISIL, sub-optimal demos | `magaisil-suboptimal` | Task I | 2 |" in text
    claims = [line for line in text.splitlines() if line.startswith("- **Claim")]
    assert [c[: len("- **Claim 1")] for c in claims] == [f"- **Claim {i}" for i in (1, 2, 3, 4, 5)]
    for i in (0, 1, 3, 4):
        # two seeds: halves of one seed each, so a yes or no cannot be replicated (report/replication.py)
        verdict = r"Verdict: \*\*(yes \(unreplicated\)|no \(unreplicated\)|inconclusive)\*\*\.$"
        assert re.search(verdict, claims[i]), claims[i]
    assert "no evaluated run of MAGAIL, sub-optimal demos on Task I. Verdict: **not judged**." in claims[2]
    additions = text.split("## What each addition contributes (Task I)")[1].split("##")[0]
    assert additions.count("Verdict: **not judged**") == 7  # no ablation row in this sweep
    assert "## Missing runs\n\nNone." in text
    # the perturbed-start test beside the paper's: 2 starts a seed, greedy and sampled, per seed in seeds.csv
    assert "| Greedy success, perturbed starts (seeds x starts) | Sampled success, perturbed starts" in text
    assert re.search(r"\| \d+% \[\d+%, \d+%\] \(2 x 2\) \|", text)
    seeds = (out / "seeds.csv").read_text()
    for measure in ("starts_greedy_success", "starts_sampled_return", "training_success", "greedy_episodes"):
        assert f"magaisil-suboptimal,task2,{measure}," in seeds or f"magaisil-suboptimal,,{measure}," in seeds
    for path in figures:
        assert f"({path.relative_to(out).as_posix()})" in text
    levels = demo_levels("task1")
    for demos in ("optimal", "suboptimal"):
        assert f"| {demos} | {levels[demos]['leader']:.1f} | {levels[demos]['follower']:.1f} |" in text


def test_a_missing_or_unfinished_run_is_reported(paper_sweep: Path, tmp_path: Path) -> None:
    """A deleted run and a FAILED one are listed as missing, and the table counts only the seeds left.

    Task I only (the full report's path, with fewer evaluations): the other tasks add nothing here.
    """
    shutil.copy(paper_sweep / "mlflow.db", tmp_path / "mlflow.db")
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    client = MlflowClient(uri)
    exp = client.get_experiment_by_name("paper-task1")
    by_dir = {r.data.tags["run_dir"]: r.info.run_id for r in client.search_runs([exp.experiment_id])}
    deleted = paper_sweep / "sweep" / "task1" / "magail-optimal" / "seed1"
    failed = paper_sweep / "sweep" / "task1" / "magaisil-suboptimal" / "seed0"
    client.delete_run(by_dir[str(deleted.resolve())])
    client.set_terminated(by_dir[str(failed.resolve())], "FAILED")
    text = report(
        paper_sweep / "sweep",
        tmp_path / "report",
        eval_episodes=1,
        tracking_uri=uri,
        tasks=("task1",),
        starts=0,
    ).read_text()
    section = text.split("## Missing runs")[1].split("##")[0]
    assert re.search(r"- magail-optimal seed 1 \(.*seed1\): no MLflow run tagged run_dir=", section)
    assert re.search(
        r"- magaisil-suboptimal seed 0 \(.*seed0\): MLflow run \w+ is FAILED, not FINISHED", section
    )
    assert "2 finished runs, 2 missing" in text
    assert sorted(ROW.findall(text)) == [
        ("magail-optimal", "Task I", "1"),
        ("magaisil-suboptimal", "Task I", "1"),
    ]


def test_the_latest_sweep_is_the_default(tmp_path: Path) -> None:
    """``make report`` without SWEEP: the sweep whose multirun.yaml was written last."""
    from magaisil.report.cli import latest_sweep

    with pytest.raises(FileNotFoundError, match="no sweep under"):
        latest_sweep(tmp_path)
    for i, name in enumerate(["paper", "2026-01-02_10-00-00", "ablation"]):
        (tmp_path / name).mkdir()
        (tmp_path / name / "multirun.yaml").write_text("hydra: {}\n")
        os.utime(tmp_path / name / "multirun.yaml", ns=(10**18 + i * 10**9, 10**18 + [2, 0, 1][i] * 10**9))
    (tmp_path / "not-a-sweep").mkdir()
    assert latest_sweep(tmp_path) == tmp_path / "paper"


def test_another_sweeps_jobs_join_the_report_once(paper_sweep: Path, tmp_path: Path) -> None:
    """``--with DIR``: a row trained by another sweep joins the report (the workload study's unlimited row
    from the paper sweep); a job named twice (here the whole sweep after one of its jobs) counts once."""
    sweep = paper_sweep / "sweep"
    path = main(
        [
            str(sweep / "task1" / "magaisil-suboptimal"),
            "--with",
            str(sweep / "task1" / "magail-optimal"),
            "--with",
            str(sweep),
            "--eval-episodes",
            "1",
            "--starts",
            "0",
            "--out",
            str(tmp_path / "report"),
        ]
    )
    text = path.read_text()
    assert f"with the jobs of `{sweep / 'task1' / 'magail-optimal'}`, `{sweep}`, 4 finished runs" in text
    rows = sorted(set(ROW.findall(text)))
    assert rows == sorted((a, t, "2") for a in ("magaisil-suboptimal", "magail-optimal") for t in TASK_NAMES)
    with pytest.raises(SystemExit):
        main([str(sweep), "--with", str(tmp_path / "nowhere")])
