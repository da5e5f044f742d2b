"""``report.md``: demonstration levels, the results table, the claims and contributions, training, missing
runs, the machine and the figures."""

from __future__ import annotations

import datetime as dt
import math
import os
import platform
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path

from omegaconf import OmegaConf

from magaisil.data.demos import DemoStoreError
from magaisil.envs.core import END_REASONS
from magaisil.report.contributions import contributions
from magaisil.report.labels import DEMOS, DESCRIPTIONS, FEATURED, GROUPS, TASK_LABELS, title
from magaisil.report.replication import FRAGILE, Split, load_split, replicate, table
from magaisil.report.robust import interval_name
from magaisil.report.rows import (
    CONFIDENCE,
    FINAL_EPISODES,
    PAPER_SCOPE,
    WINDOW,
    Row,
    Scope,
    Summary,
    firsts,
    scope_levels,
    starts_view,
    training_scopes,
    training_summary,
)
from magaisil.report.runs import STARTS, Missing, Run
from magaisil.report.verdicts import CLOSE, MIN_SEEDS, NEEDS, SHARE, claims, fmt

Levels = Mapping[str, Mapping[str, float]]


def _ends(counter: Counter) -> str:
    return ", ".join(f"{r} {counter[r]}" for r in END_REASONS if counter[r]) or "-"


def _firsts(firsts: Mapping[str, int | None]) -> str:
    return " / ".join("never" if n is None else str(n) for n in firsts.values())


def _duration(s: Summary) -> str:
    if math.isnan(s.mean):
        return "n/a"
    if s.n < MIN_SEEDS:
        return f"{s.mean:.0f} s ({NEEDS})" if s.mean < 120 else f"{s.mean / 60:.1f} min ({NEEDS})"
    if s.mean < 120:
        return f"{s.mean:.0f} ± {s.half:.0f} s"
    return f"{s.mean / 60:.1f} ± {s.half / 60:.1f} min"


def results_table(rows: Sequence[Row], levels: Mapping[str, Mapping[str, float]]) -> list[str]:
    """One line per row and task; an agent absent from a row (another formation) shows n/a."""
    if not rows:
        return ["No finished runs."]
    agents = list(rows[0].returns)
    names = " / ".join(agents)
    kinds = [kind for kind in STARTS if any(kind in r.starts for r in rows)]
    head = (
        ["Row", "Label", "Task", "Seeds"]
        + [f"{a} return" for a in agents]
        + ["Success, the paper's test (seeds x episodes)"]
        + [f"{kind.capitalize()} success, perturbed starts (seeds x starts)" for kind in kinds]
        + [
            "Termination reasons",
            f"Episodes to sub-optimal level ({names})",
            f"Episodes to optimal level ({names})",
            "Training wall time per seed",
        ]
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        first = firsts(r, levels)
        per_seed = f" ({r.seeds} x {r.episodes // r.seeds})" if r.seeds and r.episodes % r.seeds == 0 else ""
        success = "n/a" if math.isnan(r.success_rate) else f"{r.success_rate:.0%} of {r.episodes}{per_seed}"
        cells = (
            [title(r.label), f"`{r.label}`", TASK_LABELS.get(r.task, r.task), str(r.seeds)]
            + [fmt(r.returns[a]) if a in r.returns else "n/a" for a in agents]
            + [success]
            + [_rate_cell(r, kind) for kind in kinds]
            + [
                _ends(r.end_reasons),
                _firsts(first["suboptimal"]),
                _firsts(first["optimal"]),
                _duration(r.wall_s),
            ]
        )
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _has_starts(rows: Sequence[Row]) -> bool:
    return any(r.starts for r in rows)


def _starts_text(rows: Sequence[Row]) -> str:
    """What the perturbed-start columns count, and that the claims read them instead of the paper's test."""
    if not _has_starts(rows):
        return ""
    k = max(r.starts_k for r in rows)
    return (
        f"Perturbed starts: each seed's final policy from the same {k} seeded starts per task "
        "(conf/evaluate.yaml's `perturbed` range), greedy and sampled; the seeds' mean success rate with its "
        f"{CONFIDENCE:.0%} {interval_name()} interval (seeds x starts). A greedy policy's paper test is one "
        "trajectory per seed, so the claims' greedy returns and success read the perturbed starts; the "
        "paper's single-start columns stay beside them. "
    )


def _rate_cell(row: Row, kind: str) -> str:
    """A perturbed-start success: the seeds' mean rate [95 % interval], and what it counts."""
    s = row.starts.get(kind, {}).get("success")
    if s is None or s.n == 0:
        return "n/a"
    counts = f"({s.n} x {row.starts_k})"
    if s.n < MIN_SEEDS:
        return f"{s.mean:.0%} {counts} ({NEEDS})"
    return f"{s.mean:.0%} [{s.low:.0%}, {s.high:.0%}] {counts}"


def training_environment(runs: Sequence[Run]) -> str:
    """The versions and CPU capability the runs trained with (their ``env.*`` tags), each distinct one with
    its count: per-seed numbers reproduce only there; on another CPU, the verdicts and intervals should."""
    keys = ("torch", "torchrl", "tensordict", "numpy", "python", "cpu_capability", "machine")
    counts = Counter(
        ", ".join(f"{k} {r.environment[k]}" for k in keys if k in r.environment) or "not recorded"
        for r in runs
    )
    return "; ".join(f"{text} ({n} runs)" for text, n in counts.most_common()) or "no runs"


def machine_lines(runs: Sequence[Run], sweep_dir: Path, report_s: float) -> list[str]:
    import torch

    multirun = sweep_dir / "multirun.yaml"
    launcher, threads = "unknown", "unknown"
    if multirun.is_file():
        cfg = OmegaConf.load(multirun)
        target = str(OmegaConf.select(cfg, "hydra.launcher._target_", default="unknown"))
        n_jobs = OmegaConf.select(cfg, "hydra.launcher.n_jobs", default=None)
        launcher = target.rsplit(".", 1)[-1] + (f", n_jobs {n_jobs}" if n_jobs is not None else "")
        threads = str(OmegaConf.select(cfg, "torch_threads", default="unknown"))
    starts = [r.start_ms for r in runs]
    ends = [r.end_ms for r in runs if r.end_ms]
    elapsed = (max(ends) - min(starts)) / 60000 if starts and ends else math.nan
    total = sum(r.wall_s for r in runs if not math.isnan(r.wall_s)) / 60
    return [
        f"- Report machine: {platform.platform()}, {platform.machine()}, {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}, torch {torch.__version__}",
        f"- Training environment: {training_environment(runs)}",
        f"- Sweep launcher: {launcher}; torch_threads per job: {threads}",
        f"- Sweep elapsed (first run start to last run end, from MLflow): {elapsed:.1f} min; "
        f"training wall time summed over runs: {total:.1f} min",
        f"- This report (checkpoint download, greedy evaluations, figures): {report_s / 60:.1f} min",
    ]


def shown_path(path: Path, cwd: Path | None = None) -> str:
    """A path as the report prints it: relative to the working directory when it lies below it (what a
    user typed, ``outputs/sweeps/paper``), never the absolute path of the machine that made the report."""
    cwd = Path.cwd() if cwd is None else cwd
    if path.is_absolute():
        try:
            return path.relative_to(cwd.resolve()).as_posix() or "."
        except ValueError:
            return path.as_posix()
    return path.as_posix()


def judged_scope(runs: Sequence[Run], levels: Levels) -> tuple[Scope | None, Levels | None, str]:
    """The task and dynamics the claims are judged on (the runs' own), its demonstrations' levels (None:
    not judged) and why not. ``levels``: the paper's Task I levels, used for a Task I sweep."""
    scopes = training_scopes(runs)
    if not scopes or scopes == [PAPER_SCOPE]:
        return PAPER_SCOPE, levels, ""
    if len(scopes) > 1:
        mixed = " and ".join(s.text for s in scopes)
        return None, None, f"the sweep's runs trained on {mixed}: report each training task's sweep alone"
    try:
        return scopes[0], scope_levels(scopes[0]), ""
    except (DemoStoreError, FileNotFoundError) as err:
        return scopes[0], None, f"no shipped demonstrations of {scopes[0].text} to set the levels ({err})"


def verdict_lines(
    rows: Sequence[Row], scope: Scope | None, levels: Levels | None, why: str, split: Split
) -> tuple[list[str], list[str]]:
    """The claims' and the contributions' markdown under the replication protocol (table, then bullets)."""
    if scope is None or levels is None:
        note = [f"Not judged: {why}."]
        return note, note
    out, viewed = [], [starts_view(r) for r in rows]  # the perturbed-start test where it ran
    for judge in (
        lambda r: claims(r, levels, scope.task),
        lambda r: contributions(r, task=scope.task),
    ):
        found = replicate(judge, viewed, split)
        out.append([*table(found, split), "", *[v.line() for v in found]])
    return out[0], out[1]


def write_markdown(
    path: Path,
    *,
    sweep_dir: Path,
    runs: Sequence[Run],
    missing: Sequence[Missing],
    rows: Sequence[Row],
    also: Sequence[Path] = (),
    levels: Mapping[str, Mapping[str, float]],
    eval_episodes: int,
    curves: Sequence[Path],
    task_figures: Mapping[str, Sequence[Path]],
    report_s: float,
    extra: Sequence[str] = (),
    split: Split | None = None,
) -> Path:
    """``extra``: further sections (the workload study's), placed before the missing runs. The claims are
    judged on the task and dynamics the runs trained on (``levels``: Task I's, for a Task I sweep), each
    verdict replicated on two halves of the seeds (``split``; default ``conf/report/replication.yaml``)."""
    out = path.parent
    split = load_split() if split is None else split
    scope, judged_levels, why = judged_scope(runs, levels)
    shown_levels = judged_levels or levels
    scope_text = (scope or PAPER_SCOPE).text
    claim_lines, contribution_lines = verdict_lines(rows, scope, judged_levels, why, split)
    rel = [p.relative_to(out).as_posix() for p in curves]
    train = training_summary(runs)
    labels = list(dict.fromkeys(r.label for r in rows))
    agents = runs[0].agents if runs else []
    lines = [
        f"# Results of sweep `{sweep_dir.name}`",
        "",
        f"Sweep `{shown_path(sweep_dir)}`"
        + (" with the jobs of " + ", ".join(f"`{shown_path(d)}`" for d in also) if also else "")
        + f", {len(runs)} finished runs, {len(missing)} missing; generated "
        f"{dt.datetime.now().isoformat(timespec='seconds')}. Metrics, checkpoints and wall times are "
        "read from MLflow; every per-seed value behind an interval is in `seeds.csv` beside this file.",
        "",
        f"## Demonstration levels ({scope_text if judged_levels else PAPER_SCOPE.text})",
        "",
        "| Demonstrations | " + " | ".join(GROUPS) + " |",
        "|---|" + "---|" * len(GROUPS),
    ]
    lines += [f"| {d} | " + " | ".join(f"{shown_levels[d][g]:.1f}" for g in GROUPS) + " |" for d in DEMOS]
    lines += [
        "",
        "## Results",
        "",
        f"Returns: mean greedy evaluation return over seeds ± the half-width of its {CONFIDENCE:.0%} "
        f"{interval_name()} interval (the IQM is in the robust-aggregate section), each seed's "
        f"final policy run {eval_episodes} greedy episode(s) per task "
        "(identical ones without env disturbances, so the interval is the spread over seeds). "
        "Success and termination reasons count those episodes (the paper's test; seeds x episodes). "
        + _starts_text(rows)
        + "Episodes to a level: training episodes "
        f"on {scope_text} until the seed-mean of the {WINDOW}-episode moving average of the training curve "
        "first reaches the demonstrations' level (the curve of the learning-curve figures), or never.",
        "",
        *results_table(rows, shown_levels),
        "",
        "Rows:",
        "",
        *[
            f"- `{k}` ({title(k)}): {DESCRIPTIONS.get(k, 'not part of the planned experiment')}"
            for k in labels
        ],
        "",
        f"## The paper's claims, for the faithful method ({scope_text})",
        "",
        f"Each claim rests on {CONFIDENCE:.0%} {interval_name()} intervals of the seed mean of "
        f"the greedy return on the task the runs trained on ({scope_text}; the paper's is Task I"
        + ("; from the perturbed starts, each seed's mean over its starts" if _has_starts(rows) else "")
        + ") "
        f"and of the training return (stochastic policy, mean of each seed's last {FINAL_EPISODES} "
        "episodes), "
        "for every agent: **yes** when every interval lies on the claimed side of its threshold, **no** when "
        "one lies on the other side, **inconclusive** when one straddles it, *not judged* when a row is "
        f"missing. *Reaches {SHARE:.0%} of a row*: the interval of (row - {SHARE:.0%} x reference) "
        f"at or above 0. *Stays at the level* (claim 3, two-sided): the interval lies within {CLOSE:.0%} of "
        "it; wholly below or above that band: *no, below* / *no, above*. *As well as* (transfer): per task, "
        f"the greedy success rate within {CLOSE:.0%} points of the reference row's own and the mean return "
        f"within {CLOSE:.0%} of its own or better; below it with overlapping intervals: inconclusive. A row "
        f"of one seed has no interval: its cells and every claim resting on it say *{NEEDS}*. Episodes "
        "until a level: the seed-mean of the "
        f"{WINDOW}-episode training mean. "
        "**Replication**: each claim is judged on all seeds and again on each of two disjoint halves of "
        "them; a yes or no is *decided* only where both halves reach it too, else it is "
        f"**{FRAGILE}** (a fresh set of seeds may overturn it), with both halves' numbers; an "
        "inconclusive whole stays inconclusive; with fewer than two seeds in a half, *unreplicated*. "
        "**Held-out seeds** (named in `conf/report/replication.yaml` before anything ran, never the tuning "
        "seed): where the sweep ran them, all seeds means the main seeds, and the held-out seeds are "
        "judged apart; the verdict cell says where they disagree.",
        "",
        *claim_lines,
        "",
        f"## What each addition contributes ({scope_text})",
        "",
        "The probability of improvement P(a seed with the addition beats a seed without it) with its "
        f"{CONFIDENCE:.0%} stratified-bootstrap interval (rliable), greedy and training return per agent: "
        "*helps* when the interval lies above 0.5, *hurts* when below, else *no measurable difference*; "
        f"the {interval_name()} interval of the difference of means stands beside it; at least 2 seeds per "
        "row. "
        f"The same replication: helps or hurts is decided only where both halves of the seeds agree, else "
        f"*{FRAGILE}*.",
        "",
        *contribution_lines,
        "",
        f"## Training ({scope_text})",
        "",
        "| Row | Episodes per seed | "
        + "".join(f"Final {a} return (last {FINAL_EPISODES}) | " for a in agents)
        + "Success | Termination reasons |",
        "|---|---|" + "---|" * (len(agents) + 2),
    ]
    for key, t in train.items():
        finals = " | ".join(fmt(s) for s in t["final"].values())
        episodes = ", ".join(map(str, t["episodes"]))
        lines.append(f"| {title(key)} | {episodes} | {finals} | {t['success']:.0%} | {_ends(t['ends'])} |")
    lines += ["", *extra] if extra else []
    lines += ["", "## Missing runs", ""]
    lines += [f"- {m.job.name} ({m.job.run_dir or 'no job directory'}): {m.reason}" for m in missing] or [
        "None."
    ]
    fallback = [r for r in runs if r.checkpoint_source != "artifact"]
    if fallback:
        lines += ["", "Checkpoints not taken from the MLflow artifact `checkpoint/checkpoint.pt`:", ""]
        lines += [
            f"- {r.job.name}: "
            + (
                "read from its run_dir, the artifact is missing"
                if r.checkpoint_source == "run_dir"
                else "none found, not evaluated"
            )
            for r in fallback
        ]
    lines += [
        "",
        "## Machine and time",
        "",
        *machine_lines(runs, sweep_dir, report_s),
        "",
        "## Figures",
        "",
        f"Learning curves ({scope_text}, mean over seeds, {CONFIDENCE:.0%} Student-t band, "
        f"{WINDOW}-episode moving average, up to the shortest seed's episode count; red: the "
        "demonstrations' levels): the paper's three rows, the additions and baselines, the trainer-noise "
        "study, other rows.",
        "",
    ]
    lines += [f"![{p}]({p})" for p in rel]
    shown = [k for k in FEATURED if any(r.job.key == k for r in runs)]
    compared = " and ".join(title(k) for k in shown) or "every row"
    lines += [
        "",
        f"Greedy test of the final policies of {compared} (per algorithm the seed with the median "
        "total return), Task I with the sub-optimal demonstration in red:",
        "",
    ]
    for task, paths in task_figures.items():
        links = ", ".join(f"[{p.stem}]({p.relative_to(out).as_posix()})" for p in paths)
        lines.append(f"- {TASK_LABELS.get(task, task)}: {links}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
