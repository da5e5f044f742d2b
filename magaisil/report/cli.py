"""The paper's results from a finished sweep: ``python -m magaisil.report outputs/sweeps/paper``
(without a directory: the latest sweep under ``outputs/sweeps/``, the one a sweep's last line names).

The sweep directory says which jobs there should be (Hydra's ``multirun.yaml`` and each job's ``.hydra/``);
everything measured is read back from MLflow, the record every job writes, so the report shows what was
logged and a job whose run is missing or did not finish is listed as missing instead of quietly shrinking a
mean. Each final policy (the run's ``checkpoint/`` artifact) is then evaluated greedily on Tasks I-III, the
paper's transfer test. Output, under ``outputs/reports/<sweep name>/``: learning curves, the trajectory and
time-series figures of MAGAISIL-suboptimal against MAGAIL-optimal per task, and ``report.md`` with the
table, a verdict per claim of the paper and per addition, the missing runs and the machine.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from magaisil.cli import quiet_libraries
from magaisil.report import aggregates, experts, workload
from magaisil.report.figures import write_learning_curves, write_task_figures
from magaisil.report.jobs import find_jobs
from magaisil.report.labels import TASKS
from magaisil.report.markdown import judged_scope, write_markdown
from magaisil.report.rows import aggregate, write_seed_table
from magaisil.report.runs import demo_levels, evaluate_runs, load_runs
from magaisil.report.workload_markdown import markdown as workload_markdown


def report(
    sweep_dir: Path,
    out: Path,
    *,
    eval_episodes: int = 5,
    tracking_uri: str | None = None,
    experiment: str | None = None,
    tasks: Sequence[str] = TASKS,
    also: Sequence[Path] = (),
    starts: int | None = None,
) -> Path:
    """Load, evaluate, aggregate, draw and write; returns the path of ``report.md``. ``also``: further sweep
    directories whose jobs join the report (a study's row trained by another sweep, e.g. the workload study's
    unlimited row from the paper's), each job once. ``starts``: perturbed starts per task and policy, greedy
    and sampled (None: conf/evaluate.yaml's ``perturbed.starts``; 0: the paper's test alone)."""
    t0 = time.perf_counter()
    jobs = find_jobs(sweep_dir)
    if not jobs:
        raise FileNotFoundError(f"{sweep_dir}: no Hydra jobs (.hydra/config.yaml) and no multirun.yaml")
    for other in also:
        more = find_jobs(other)
        if not more:
            raise FileNotFoundError(f"{other}: no Hydra jobs (.hydra/config.yaml) and no multirun.yaml")
        seen = {(j.job_dir, j.seed) for j in jobs if j.job_dir is not None}
        jobs += [j for j in more if j.job_dir is None or (j.job_dir, j.seed) not in seen]
    with tempfile.TemporaryDirectory(prefix="magaisil-report-") as tmp:
        runs, missing = load_runs(jobs, Path(tmp), tracking_uri=tracking_uri, experiment=experiment)
        evaluate_runs(runs, eval_episodes, tasks, starts)
    # The demonstrations' levels of the task the runs trained on (the figures' red lines and the claims);
    # a sweep over several training tasks has none of its own, and its text says its claims are not judged.
    levels = judged_scope(runs, demo_levels("task1"))[1] or demo_levels("task1")
    rows = aggregate(runs, tasks)
    out.mkdir(parents=True, exist_ok=True)
    write_seed_table(rows, out / "seeds.csv", runs)
    curves = write_learning_curves(runs, levels, out)
    task_figures = write_task_figures(runs, out, tasks)
    robust = aggregates.section(rows, aggregates.write_figures(runs, rows, levels, out), out)
    study = workload.points(runs, levels)  # the workload study's rows, when the sweep has them
    figure = workload.write_figure(study, levels, out)
    study_lines = workload_markdown(study, workload.load_assumption(), figure, out)
    expert_lines = experts.section(runs, rows, levels, out)  # when the sweep has two sub-optimal experts
    return write_markdown(
        out / "report.md",
        sweep_dir=sweep_dir,
        also=also,
        runs=runs,
        missing=missing,
        rows=rows,
        levels=levels,
        eval_episodes=eval_episodes,
        curves=curves,
        task_figures=task_figures,
        report_s=time.perf_counter() - t0,
        extra=[
            *robust,
            *(["", *expert_lines] if expert_lines else []),
            *(["", *study_lines] if study_lines else []),
        ],
    )


SWEEPS = Path("outputs") / "sweeps"


def latest_sweep(root: Path = SWEEPS) -> Path:
    """The sweep under ``root`` whose ``multirun.yaml`` was written last (Hydra writes it at the start)."""
    found = sorted(root.glob("*/multirun.yaml"), key=lambda p: p.stat().st_mtime_ns)
    if not found:
        raise FileNotFoundError(f"no sweep under {root} (no */multirun.yaml): name the sweep directory")
    return found[-1].parent


def main(argv: Sequence[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(prog="python -m magaisil.report", description=__doc__.split("\n")[0])
    parser.add_argument(
        "sweep_dir",
        type=Path,
        nargs="?",
        help=f"the Hydra sweep directory (hydra.sweep.dir; default: the latest under {SWEEPS})",
    )
    parser.add_argument(
        "--experiment", help="MLflow experiment (default: each job's mlflow.experiment, else its task name)"
    )
    parser.add_argument("--tracking-uri", help="MLflow tracking URI (default: the jobs' mlflow.tracking_uri)")
    parser.add_argument("--eval-episodes", type=int, default=5, help="greedy episodes per policy and task")
    parser.add_argument(
        "--starts",
        type=int,
        help="perturbed starts per task and policy, greedy and sampled (default: conf/evaluate.yaml's "
        "perturbed.starts; 0: the paper's single-start test alone)",
    )
    parser.add_argument("--out", type=Path, help="output folder (default: outputs/reports/<sweep name>)")
    parser.add_argument(
        "--with",
        dest="also",
        type=Path,
        action="append",
        default=[],
        metavar="SWEEP_DIR",
        help="another sweep directory whose jobs join this report (repeatable; each job counts once)",
    )
    parser.add_argument(
        "--verbose", action="store_true", help="let torchrl's and MLflow's INFO lines through"
    )
    args = parser.parse_args(argv)
    quiet_libraries(args.verbose, ("torchrl", "mlflow"))
    try:
        sweep_dir = (args.sweep_dir or latest_sweep()).resolve()
    except FileNotFoundError as err:
        parser.error(str(err))
    if not sweep_dir.is_dir():
        parser.error(f"{sweep_dir} is not a directory")
    for other in args.also:
        if not other.is_dir():
            parser.error(f"--with {other} is not a directory")
    if args.eval_episodes < 1:
        parser.error("--eval-episodes must be >= 1")
    if args.starts is not None and args.starts < 0:
        parser.error("--starts must be >= 0")
    out = args.out or Path("outputs") / "reports" / sweep_dir.name
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")  # one bar per checkpoint is noise
    path = report(
        sweep_dir,
        out,
        eval_episodes=args.eval_episodes,
        tracking_uri=args.tracking_uri,
        experiment=args.experiment,
        also=[d.resolve() for d in args.also],
        starts=args.starts,
    )
    print(f"report: {path}", file=sys.stderr)
    return path
