"""The report's figures: learning curves per figure group (paper, ablations, noise study) and agent group,
and the paper's trajectory and time-series figures of the featured rows per task."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from magaisil.envs.core import group_of
from magaisil.plotting import plot_learning_curves, save_figure
from magaisil.report.labels import FEATURED, GROUPS, TASKS, curve_figures, title
from magaisil.report.rows import CONFIDENCE, WINDOW, by_label, stack_curves
from magaisil.report.runs import Run


def write_learning_curves(
    runs: Sequence[Run], levels: Mapping[str, Mapping[str, float]], out: Path
) -> list[Path]:
    """``learning_curve_<figure>_<group>.png``: every row of the sweep in at least one figure."""
    groups = by_label(runs)
    if not groups:
        return []
    agents = next(iter(groups.values()))[0].agents
    lines = {"optimal demos": levels["optimal"], "sub-optimal demos": levels["suboptimal"]}
    paths = []
    for figure, labels in curve_figures(groups).items():
        for g in GROUPS:
            agent = next(a for a in agents if group_of(a) == g)
            curves = {
                title(k): stack_curves([r.curves[agent] for r in groups[k]], shortest=True) for k in labels
            }
            fig = plot_learning_curves(
                curves,
                agent_label=f"{g} ({agent}), Task I, {figure}",
                confidence=CONFIDENCE,
                levels={k: v[g] for k, v in lines.items()},
                smooth=WINDOW,
            )
            paths.append(save_figure(fig, out / f"learning_curve_{figure}_{g}.png"))
    return paths


def representative(runs: Sequence[Run], task: str) -> Run | None:
    """The seed with the median total greedy return on ``task``: typical, not the best one picked."""
    scored = sorted(
        (
            sum(np.mean([ep.agents[a].eval_return for ep in r.evals[task]]) for a in r.agents),
            r.job.seed or 0,
            i,
        )
        for i, r in enumerate(runs)
        if task in r.evals
    )
    return runs[scored[(len(scored) - 1) // 2][2]] if scored else None


def write_task_figures(runs: Sequence[Run], out: Path, tasks: Sequence[str] = TASKS) -> dict[str, list[Path]]:
    """The paper's trajectory, wall-distance, leader-distance and heading figures per task."""
    from magaisil.envs.geometry import load_task
    from magaisil.evaluate import reference_episode, write_plots

    groups = by_label(runs)
    shown = [k for k in FEATURED if k in groups] or list(groups)
    figures = {}
    for task in tasks:
        episodes = {}
        for key in shown:
            r = representative(groups[key], task)
            if r is not None:
                episodes[f"{title(key)} (seed {r.job.seed})"] = r.evals[task][0]
        if episodes:
            reference = reference_episode(task, "suboptimal") if task == "task1" else None
            figures[task] = write_plots(load_task(task), episodes, out / task, reference)
    return figures
