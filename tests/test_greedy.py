"""magaisil.greedy: the deterministic test rules, where a greedy trajectory becomes unrecoverable, the
branching rollout on a real checkpoint, and the figure."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from mlflow.tracking import MlflowClient

from magaisil.envs.geometry import load_task
from magaisil.evaluate import evaluate_checkpoint
from magaisil.greedy import (
    GreedyTrace,
    deterministic_action,
    rule_success,
    seed_table,
    trace_greedy,
    write_seed_table,
)
from magaisil.plotting.greedy import plot_greedy_trace
from magaisil.train import CONF_DIR, train

RUDDER = torch.tensor([-14.0, -20.0, 0.0, 14.0, 20.0])


def test_argmax_and_mean_rudder_differ_on_a_split_policy() -> None:
    # 40 % hard left (-20), 35 % right (14), 25 % straight: the argmax turns hard left, while the sampled
    # policy's mean rudder is 0.4 * -20 + 0.35 * 14 = -3.1 deg, nearest to going straight.
    logits = torch.log(torch.tensor([[0.0001, 0.40, 0.25, 0.35, 0.0]]).clamp_min(1e-12))
    assert deterministic_action(logits, "argmax", RUDDER).tolist() == [1]
    assert deterministic_action(logits, "mean_rudder", RUDDER).tolist() == [2]
    # a confident policy: both rules agree
    sure = torch.log(torch.tensor([[0.01, 0.01, 0.01, 0.96, 0.01]]))
    assert deterministic_action(sure, "mean_rudder", RUDDER).tolist() == [3]
    with pytest.raises(ValueError, match="rule"):
        deterministic_action(sure, "median", RUDDER)


def trace(branch_success: list[float], greedy_success: bool = False) -> GreedyTrace:
    steps = 60
    p = np.full((steps, 5), 0.2)
    p[:30] = [0.05, 0.05, 0.8, 0.05, 0.05]  # confident, then split from step 30 on
    return GreedyTrace(
        task="task1",
        action_names=["l1", "l2", "s", "r1", "r2"],
        rudder_deg=RUDDER.tolist(),
        probs={"follower": p, "leader": p},
        heading_deviation_deg=np.linspace(0, 61, steps),
        leader_distance=np.full(steps, 18.0),
        greedy_end="success" if greedy_success else "heading_deviation",
        greedy_success=greedy_success,
        branch_steps=np.arange(0, steps, 10),
        branch_success=np.asarray(branch_success),
        sampled_heading_deg=np.zeros((3, steps)),
        sampled_success=branch_success[0],
    )


def test_unrecoverable_is_the_branch_after_the_last_that_some_continuation_saves() -> None:
    # a continuation succeeds at steps 0-20 and once more at 30 (a lucky one): lost from step 40
    assert trace([0.9, 0.8, 0.5, 0.05, 0.0, 0.0]).unrecoverable_step() == 40
    assert trace([0.0] * 6).unrecoverable_step() == 0
    assert trace([0.9] * 6).unrecoverable_step() is None  # saved up to the last branch
    assert trace([0.9] * 6, greedy_success=True).unrecoverable_step() is None
    assert trace([0.9] * 6).parting_step() == 30


def test_figure_has_the_four_panels_and_marks_the_step() -> None:
    fig = plot_greedy_trace(trace([0.9, 0.8, 0.5, 0.05, 0.0, 0.0]))
    axes = [a for a in fig.axes if a.get_ylabel() in ("a_F (deg)",) or "P(action)" in a.get_ylabel()]
    assert len(axes) == 3
    marks = [line for line in fig.axes[0].lines if list(line.get_xdata()) == [40, 40]]
    assert len(marks) == 1


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory, empty_db) -> Path:
    """A MAGAISIL run of one batch with a BC warm start (as tests/test_evaluate.py's), so the policy is not
    uniform."""
    root = tmp_path_factory.mktemp("greedy")
    shutil.copy(empty_db, root / "mlflow.db")
    overrides = [
        "num_envs=4",
        "rollout_steps=16",
        "episodes=4",
        "progress=false",
        "plot_every=0",
        "task.goal=[40.0,0.0]",
        "algo.bc_warmstart_steps=30",
        "algo.bc_batch_size=64",
        "algo.discriminator.batch_size=64",
        f"run_dir={root / 'run'}",
        f"mlflow.tracking_uri=sqlite:///{root}/mlflow.db",
    ]
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("train", overrides=overrides)
    assert train(cfg)[0]["status"] == "FINISHED"
    return root / "run"


def test_traced_greedy_trajectory_is_the_evaluations(run_dir: Path) -> None:
    (episode,) = evaluate_checkpoint(run_dir / "checkpoint.pt", load_task("task1"), episodes=1, greedy=True)
    got = trace_greedy(run_dir, "task1", samples=2, stride=10)
    assert got.steps == episode.length
    assert got.greedy_end == episode.end_reason
    follower = episode.agents["follower_0"]
    np.testing.assert_array_equal(got.heading_deviation_deg, np.degrees(follower.heading_deviation))
    assert got.branch_steps.tolist() == list(range(0, episode.length, 10))
    assert got.sampled_heading_deg.shape[0] == 2
    assert rule_success(run_dir, "task1", "argmax") == float(episode.success)


def test_seed_table_reads_the_training_return_and_tests_each_seed(run_dir: Path, tmp_path: Path) -> None:
    batch = tmp_path / "batch"
    batch.mkdir()
    (batch / "seed0").symlink_to(run_dir)  # a batch dir holds seed<k>/ run dirs
    uri = f"sqlite:///{run_dir.parent / 'mlflow.db'}"
    (row,) = seed_table(batch, uri, episodes=2)
    client = MlflowClient(tracking_uri=uri)
    (run,) = client.search_runs([e.experiment_id for e in client.search_experiments()])
    history = [m.value for m in client.get_metric_history(run.info.run_id, "eval_return.follower_0")]
    assert len(history) == 4  # the run's 4 episodes, fewer than the report's last 50: all of them
    assert row["train_follower_0"] == pytest.approx(np.mean(history), abs=0.005)
    assert row["greedy_task1"] == rule_success(run_dir, "task1", "argmax")
    assert row["mean_rudder_task1"] == rule_success(run_dir, "task1", "mean_rudder")
    path = write_seed_table([row], tmp_path / "seeds.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert (
        header[:3] == ["seed", "train_leader_0", "train_follower_0"]
        and "perturbed_greedy_task1" not in header
    )
