"""What each started job logged to MLflow (curves, success, wall time, checkpoint) and its greedy tests."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mlflow.tracking import MlflowClient

from magaisil.data.demos import DemoStore, demo_paths
from magaisil.data.episode import Episode
from magaisil.envs.core import END_REASONS, group_of
from magaisil.report.jobs import Job
from magaisil.report.labels import DEMOS, GROUPS, SUBOPTIMAL_EXPERTS, TASKS
from magaisil.training.checkpoint import CHECKPOINT_NAME
from magaisil.training.tracking import ENVIRONMENT_TAG, EPISODES_AT


@dataclass
class Run:
    """What a finished job logged to MLflow, plus its greedy evaluations (set by :func:`evaluate_runs`)."""

    job: Job
    run_id: str
    curves: dict[str, np.ndarray]  # agent -> training eval return per episode (NaN where a step is missing)
    success: np.ndarray
    end_reasons: np.ndarray  # index into END_REASONS per training episode
    wall_s: float
    start_ms: int
    end_ms: int | None
    checkpoint: Path | None = None
    checkpoint_source: str = "none"  # artifact | run_dir | none
    evals: dict[str, list[Episode]] = field(default_factory=dict)  # task -> the paper's test
    # kind (greedy | sampled) -> task -> episodes from conf/evaluate.yaml's seeded perturbed starts, the same
    # starts for every run: a success rate per seed instead of the paper's single trajectory
    starts: dict[str, dict[str, list[Episode]]] = field(default_factory=dict)
    asked: float = math.nan  # offers the trainer was asked (judge/asked, last value); NaN: none logged
    # The last value of every other ``judge/*`` metric (e.g. ``learned_agreement``, the learned judge's
    # agreement with the trainer on its audited decisions): the workload study's learned-judge columns.
    judge: dict[str, float] = field(default_factory=dict)
    # The discriminator's diagnostics over training (``disc/<name>_<group>``, indexed by the episodes
    # finished at each batch, the last batch's value winning; see magaisil.objectives.gail): the expert
    # study reads D on demonstration pairs and on the agent's own.
    disc: dict[str, np.ndarray] = field(default_factory=dict)
    # What computed its numbers (the ``env.*`` tags: versions, CPU capability); empty for runs made before
    # they were recorded.
    environment: dict[str, str] = field(default_factory=dict)

    @property
    def agents(self) -> list[str]:
        return list(self.curves)


STARTS = ("greedy", "sampled")  # the perturbed-start tests, greedy and sampled from the same starts
DISC_PREFIXES = ("disc.d_expert_", "disc.d_agent_", "disc.accuracy_expert_", "disc.accuracy_agent_")


@dataclass
class Missing:
    job: Job
    reason: str


def metric_series(
    client: MlflowClient, run_id: str, key: str, index: Mapping[int, int] | None = None
) -> np.ndarray:
    """A metric's history as an array indexed by ``index[step]``, or without ``index`` by training episode;
    the last value logged wins, NaN where none was.

    A run logs its episodes' metrics at the frame each ended, with the episodes finished by then beside
    them (``progress.episodes``): every step of such a metric is a step of that count, and the episode is
    the count less one. Runs from before logged them at the episode number itself, from 0 (a step no count
    has: the first count is at a batch's frames), and are read as they are.
    """
    history = sorted(client.get_metric_history(run_id, key), key=lambda m: (m.step, m.timestamp))
    if index is None and history and history[0].step > 0:
        counts = {
            m.step: int(m.value) - 1 for m in client.get_metric_history(run_id, EPISODES_AT.replace("/", "."))
        }
        if all(m.step in counts for m in history):
            index = counts
    values: dict[int, float] = {}
    for m in history:
        at = m.step if index is None else index.get(m.step)
        if at is not None:
            values[at] = m.value
    out = np.full(max(values, default=-1) + 1, np.nan)
    for step, value in values.items():
        out[step] = value
    return out


def episodes_at(client: MlflowClient, run_id: str) -> dict[int, int] | None:
    """frames step -> episodes finished by then (``progress.episodes``), for a run whose per-batch metrics
    are logged against frames; None for a run logged before that, whose per-batch steps are that count."""
    points = client.get_metric_history(run_id, EPISODES_AT.replace("/", "."))
    return {m.step: int(m.value) for m in points} if points else None


def end_reason_codes(client: MlflowClient, run_id: str, logged: Iterable[str], episodes: int) -> np.ndarray:
    """Per training episode, its index into END_REASONS (NaN where unknown). A run logs each reason's count
    so far against episodes (``end.<reason>``, a step function): episode e ended with the reason whose count
    rises at e. A run from before logged the index itself (``episode.end_reason``)."""
    logged = set(logged)
    if "episode.end_reason" in logged:
        return metric_series(client, run_id, "episode.end_reason")
    codes = np.full(episodes, np.nan)
    for code, reason in enumerate(END_REASONS):
        if f"end.{reason}" not in logged:
            continue
        counts = np.full(episodes, np.nan)
        series = metric_series(client, run_id, f"end.{reason}")[:episodes]
        counts[: series.size] = series
        for i in range(1, episodes):  # the value held between the points
            if np.isnan(counts[i]):
                counts[i] = counts[i - 1]
        counts = np.nan_to_num(counts)
        codes[np.diff(counts, prepend=0.0) == 1.0] = code
    return codes


def fetch_checkpoint(
    client: MlflowClient, run_id: str, run_dir: Path | None, dst: Path
) -> tuple[Path | None, str]:
    """The final checkpoint from the run's artifact; the run_dir copy only when the artifact is missing."""
    try:
        dst.mkdir(parents=True, exist_ok=True)
        path = Path(client.download_artifacts(run_id, f"checkpoint/{CHECKPOINT_NAME}", str(dst)))
        if path.is_file():
            return path, "artifact"
    except Exception:  # MLflow raises several types for an absent artifact
        pass
    if run_dir is not None and (run_dir / CHECKPOINT_NAME).is_file():
        return run_dir / CHECKPOINT_NAME, "run_dir"
    return None, "none"


def load_runs(
    jobs: Sequence[Job],
    checkpoint_dir: Path,
    *,
    tracking_uri: str | None = None,
    experiment: str | None = None,
) -> tuple[list[Run], list[Missing]]:
    """Each job's newest MLflow run (by its ``run_dir`` tag); a job without a FINISHED one is missing."""
    clients: dict[str, MlflowClient] = {}
    runs: list[Run] = []
    missing: list[Missing] = []
    for job in jobs:
        if job.job_dir is None:
            missing.append(Missing(job, "never started: no job directory in the sweep"))
            continue
        uri = tracking_uri or job.tracking_uri
        name = experiment or job.experiment
        client = clients.setdefault(uri, MlflowClient(tracking_uri=uri))
        exp = client.get_experiment_by_name(name)
        found = (
            []
            if exp is None
            else client.search_runs(
                [exp.experiment_id],
                filter_string=f"tags.run_dir = '{job.run_dir}'",
                order_by=["attributes.start_time DESC"],
                max_results=1,
            )
        )
        if not found:
            missing.append(
                Missing(job, f"no MLflow run tagged run_dir={job.run_dir} in experiment {name!r} of {uri}")
            )
            continue
        r = found[0]
        if r.info.status != "FINISHED":
            missing.append(Missing(job, f"MLflow run {r.info.run_id} is {r.info.status}, not FINISHED"))
            continue
        agents = sorted(
            (k.removeprefix("eval_return.") for k in r.data.metrics if k.startswith("eval_return.")),
            key=lambda a: (group_of(a) != "leader", a),
        )
        rid = r.info.run_id
        # The job's wall time so far, logged once per batch: its largest value is the last one (in runs from
        # before the frames step, batches that finish no episode share a step: "last by step" is ambiguous).
        wall = [m.value for m in client.get_metric_history(rid, "time.wall_s")]
        ckpt, source = fetch_checkpoint(client, rid, job.run_dir, checkpoint_dir / rid)
        success = metric_series(client, rid, "episode.success")
        at = episodes_at(client, rid)  # per-batch metrics by the episodes finished at their batch
        runs.append(
            Run(
                job=job,
                run_id=rid,
                curves={a: metric_series(client, rid, f"eval_return.{a}") for a in agents},
                success=success,
                end_reasons=end_reason_codes(client, rid, r.data.metrics, success.size),
                wall_s=max(wall, default=math.nan),
                start_ms=r.info.start_time,
                end_ms=r.info.end_time,
                checkpoint=ckpt,
                checkpoint_source=source,
                asked=max((m.value for m in client.get_metric_history(rid, "judge.asked")), default=math.nan),
                judge={k.removeprefix("judge."): v for k, v in r.data.metrics.items() if k[:6] == "judge."},
                disc={
                    k.removeprefix("disc."): metric_series(client, rid, k, at)
                    for k in r.data.metrics
                    if k.startswith(DISC_PREFIXES)
                },
                environment={
                    k.removeprefix(ENVIRONMENT_TAG): v
                    for k, v in r.data.tags.items()
                    if k.startswith(ENVIRONMENT_TAG)
                },
            )
        )
    return runs, missing


def demo_levels(task: str = "task1") -> dict[str, dict[str, float]]:
    """Mean evaluation return per agent group of the shipped optimal and sub-optimal demonstrations (and of
    every further sub-optimal expert's, :data:`SUBOPTIMAL_EXPERTS`)."""
    levels = {}
    for demos in dict.fromkeys((*DEMOS, *SUBOPTIMAL_EXPERTS)):
        store = DemoStore.load(demo_paths(task, demos)[0])
        levels[demos] = {g: store.mean_episode_return(g) for g in GROUPS}
    return levels


def start_settings() -> tuple[int, int]:
    """(starts per task, their seed) of conf/evaluate.yaml's perturbed-start test; 0 starts: none."""
    from magaisil.evaluate import saved_defaults

    cfg = saved_defaults()
    return int(cfg.perturbed.starts), int(cfg.seed)


def evaluate_runs(
    runs: Sequence[Run], episodes: int, tasks: Sequence[str] = TASKS, starts: int | None = None
) -> None:
    """Greedy episodes of each final policy on each task from the paper's fixed start (the paper's test),
    and ``starts`` perturbed starts per task (default conf/evaluate.yaml's), greedy and sampled: the same
    seeded starts for every run, so rows differ by their policies, not by their luck in starts."""
    from magaisil.envs.geometry import load_task
    from magaisil.evaluate import evaluate_checkpoint

    k, seed = start_settings()
    k = k if starts is None else starts
    loaded = {t: load_task(t) for t in tasks}
    for run in runs:
        if run.checkpoint is None:
            continue
        for t, task in loaded.items():
            run.evals[t] = evaluate_checkpoint(run.checkpoint, task, episodes=episodes, greedy=True)
            for kind in STARTS if k else ():
                run.starts.setdefault(kind, {})[t] = evaluate_checkpoint(
                    run.checkpoint, task, episodes=k, greedy=kind == "greedy", seed=seed, perturbed=True
                )
