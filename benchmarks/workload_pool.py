"""What limits the workload study's rows, read from their MLflow runs (~35 s on the 170-run store)::

    python benchmarks/workload_pool.py [--db outputs/mlflow.db] [--sweep sweeps/workload]

Per row, the mean over its finished seeds of the last ``judge.accepted`` (trajectories accepted a run, the
trainer's and the learned judge's), ``pool.swaps`` (the pool's replacements of the demonstrations) and
``demos.mean_return_*`` (the demonstrations the run ended with), beside its training return (each seed's
last 50 ``eval_return`` values, read as the report reads them); then, over every budgeted run, the
correlation of a run's training return with its swaps and its final demonstrations. The pool swaps only when
it holds 2000 accepted state-action pairs of a group, so a small budget leaves the sub-optimal demonstrations
in place.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

AGENTS = ("leader_0", "follower_0")
KEYS = ("judge.accepted", "pool.swaps", "demos.mean_return_leader", "demos.mean_return_follower")


def read(db: str, sweep: str) -> dict[str, list[dict[str, float]]]:
    """Each row's finished runs (row = the job dir under ``sweep/<task>/``), one dict of values per seed; the
    training return as the report computes it (:func:`magaisil.report.runs.metric_series`, its last
    :data:`~magaisil.report.rows.FINAL_EPISODES` episodes)."""
    from mlflow.tracking import MlflowClient

    from magaisil.report.rows import FINAL_EPISODES
    from magaisil.report.runs import metric_series

    client = MlflowClient(tracking_uri=f"sqlite:///{db}")
    experiments = [e.experiment_id for e in client.search_experiments()]
    found = client.search_runs(
        experiments,
        filter_string=f"attributes.status = 'FINISHED' and attributes.run_name LIKE '{sweep}/%'",
        max_results=50000,
    )
    rows: dict[str, list[dict[str, float]]] = defaultdict(list)
    for run in found:
        uuid, metrics = run.info.run_id, run.data.metrics
        values = {
            a: float(np.nanmean(metric_series(client, uuid, f"eval_return.{a}")[-FINAL_EPISODES:]))
            for a in AGENTS
        }
        values |= {key: metrics.get(key, float("nan")) for key in KEYS}
        rows[run.info.run_name.removeprefix(f"{sweep}/").split("/")[1]].append(values)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--db", default="outputs/mlflow.db", help="the MLflow sqlite store")
    parser.add_argument("--sweep", default="sweeps/workload", help="run-name prefix of the sweep's runs")
    args = parser.parse_args()
    rows = read(args.db, args.sweep)
    if not rows:
        raise SystemExit(f"no finished run named {args.sweep}/... in {args.db}")
    print(f"{'row':66s} seeds accepted swaps  final demos L / F   training L / F")
    for row, seeds in sorted(rows.items()):
        m = {k: np.mean([s[k] for s in seeds]) for k in (*KEYS, *AGENTS)}
        print(
            f"{row:66s} {len(seeds):5d} {m['judge.accepted']:8.1f} {m['pool.swaps']:5.1f} "
            f"{m['demos.mean_return_leader']:8.1f} / {m['demos.mean_return_follower']:6.1f} "
            f"{m['leader_0']:8.1f} / {m['follower_0']:6.1f}"
        )
    budgeted = [s for row, seeds in rows.items() if "budget" in row for s in seeds]
    for agent in AGENTS:
        y = [s[agent] for s in budgeted]
        for key in ("pool.swaps", f"demos.mean_return_{agent.split('_')[0]}"):
            r = np.corrcoef([s[key] for s in budgeted], y)[0, 1]
            print(f"{agent} training return vs {key}: r = {r:.2f} over {len(budgeted)} budgeted runs")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    main()
