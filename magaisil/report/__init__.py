"""The paper's report of a finished sweep, by concern: :mod:`.jobs` (sweep discovery), :mod:`.runs` (runs
from MLflow, greedy tests), :mod:`.labels` (rows and titles), :mod:`.rows` (aggregation and statistics),
:mod:`.verdicts` (the paper's claims), :mod:`.contributions` (what each addition contributes),
:mod:`.replication` (halves and held-out seeds), :mod:`.figures`, :mod:`.markdown`, :mod:`.readme` (the
README's table from a committed seeds.csv) and :mod:`.cli`
(``python -m magaisil.report outputs/sweeps/paper``)."""

from magaisil.report.cli import main, report
from magaisil.report.contributions import contributions
from magaisil.report.jobs import Job, find_jobs, job_from_dir, planned_overrides
from magaisil.report.labels import ORDER, TITLES, title
from magaisil.report.rows import Row, Summary, aggregate, difference, first_reached, stack_curves, summarize
from magaisil.report.runs import Missing, Run, demo_levels, load_runs
from magaisil.report.verdicts import Verdict, claims

__all__ = [
    "ORDER",
    "TITLES",
    "Job",
    "Missing",
    "Row",
    "Run",
    "Summary",
    "Verdict",
    "aggregate",
    "claims",
    "contributions",
    "demo_levels",
    "difference",
    "find_jobs",
    "first_reached",
    "job_from_dir",
    "load_runs",
    "main",
    "planned_overrides",
    "report",
    "stack_curves",
    "summarize",
    "title",
]
