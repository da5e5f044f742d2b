"""magaisil.report.figures: one learning-curve figure per row group and agent group."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from report_fixtures import AGENTS, LEVELS, PNG

from magaisil.report import Job, Run
from magaisil.report.figures import write_learning_curves
from magaisil.report.labels import BC_ASSIST, NOISE, SIL


def test_learning_curve_figures_show_every_row(tmp_path: Path) -> None:
    """Rows of the paper, the ablations, the noise study and an unknown label: one figure each per group."""
    rng = np.random.default_rng(0)
    runs = [
        Run(
            job=Job(overrides=(), job_dir=tmp_path, algo=key.split("-")[0], seed=seed, label=key),
            run_id=f"{key}{seed}",
            curves={a: rng.normal(150.0, 5.0, 70 + seed) for a in AGENTS},
            success=np.ones(70),
            end_reasons=np.zeros(70),
            wall_s=10.0,
            start_ms=0,
            end_ms=1,
        )
        for key in (SIL, BC_ASSIST, NOISE[0], "my_algo-optimal")
        for seed in (0, 1)
    ]
    paths = write_learning_curves(runs, LEVELS, tmp_path / "out")
    names = ("paper", "ablations", "noise", "other")
    assert [p.name for p in paths] == [
        f"learning_curve_{n}_{g}.png" for n in names for g in ("leader", "follower")
    ]
    assert all(p.read_bytes()[:8] == PNG for p in paths)
