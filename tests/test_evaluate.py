"""Evaluation of a tiny trained checkpoint: metrics.json, the paper's plots, greedy determinism, the CLI, the
perturbed starts beside the paper's test (seeded, recorded, within the range)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from mlflow.tracking import MlflowClient

from magaisil import make_env
from magaisil.envs.core import END_REASONS
from magaisil.envs.geometry import load_task
from magaisil.evaluate import default_start_range, evaluate, evaluate_checkpoint, start_poses
from magaisil.train import CONF_DIR, train
from magaisil.training.checkpoint import load_checkpoint
from magaisil.training.seedrun import metrics_step

REPO = Path(CONF_DIR).parent
PNG = b"\x89PNG\r\n\x1a\n"
PLOTS = (
    "trajectories.png",
    "wall_distance_leader_0.png",
    "wall_distance_follower_0.png",
    "leader_distance_follower_0.png",
    "heading_deviation_follower_0.png",
    "panel.png",
)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory, empty_db: Path) -> Path:
    """A MAGAISIL run of one batch (4 episodes) with a BC warm start, so the policy is not uniform."""
    root = tmp_path_factory.mktemp("trained")
    shutil.copy(empty_db, root / "mlflow.db")
    overrides = [
        "num_envs=4",
        "rollout_steps=16",
        "episodes=4",
        "torch_threads=1",
        "progress=false",
        "plot_every=0",
        "task.goal=[40.0,0.0]",
        "algo.bc_warmstart_steps=30",
        "algo.bc_batch_size=64",
        "algo.bc_on_swap_steps=0",
        "algo.discriminator.batch_size=64",
        f"run_dir={root / 'run'}",
        f"mlflow.tracking_uri=sqlite:///{root}/mlflow.db",
    ]
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("train", overrides=overrides)
    assert train(cfg)[0]["status"] == "FINISHED"  # MLflow's artifacts go next to its store, in root
    return root / "run"


def evaluate_cfg(run_dir: Path, task: str, out_dir: Path, *overrides: str):
    """The evaluator's config; 3 perturbed starts instead of 20 (the time of a test)."""
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        given = [f"checkpoint={run_dir}", f"task={task}", f"out_dir={out_dir}", "perturbed.starts=3"]
        return compose("evaluate", overrides=[*given, *overrides])


def check_outputs(out: Path, episodes: int) -> dict:
    """metrics.json with each episode's end reason and returns, and every plot as a drawn PNG."""
    saved = json.loads((out / "metrics.json").read_text())
    assert len(saved["episodes"]) == episodes
    for i, ep in enumerate(saved["episodes"]):
        assert ep["episode"] == i
        assert ep["end_reason"] in END_REASONS[1:]
        assert ep["success"] == (ep["end_reason"] == "success")
        assert 1 <= ep["length"] <= 600
        assert set(ep["eval_return"]) == {"leader_0", "follower_0"}
        assert all(np.isfinite(v) for v in ep["eval_return"].values())
    assert saved["mean_eval_return"]["leader_0"] == pytest.approx(
        np.mean([ep["eval_return"]["leader_0"] for ep in saved["episodes"]])
    )
    assert saved["mean_length"] == pytest.approx(np.mean([ep["length"] for ep in saved["episodes"]]))
    assert saved["success_rate"] == pytest.approx(np.mean([ep["success"] for ep in saved["episodes"]]))
    for name in PLOTS:
        path = out / name
        assert path.is_file(), name
        assert path.read_bytes()[:8] == PNG, name
        assert path.stat().st_size > 5_000, name  # a drawn figure, not an empty canvas
    assert sorted(p.name for p in out.glob("*.png")) == sorted(PLOTS)
    return saved


def test_evaluation_on_task1_writes_metrics_and_the_papers_plots(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "task1"
    metrics = evaluate(evaluate_cfg(run_dir, "task1", out))
    assert check_outputs(out, 3) == json.loads(json.dumps(metrics))


def test_evaluate_cli_on_task2(run_dir: Path, tmp_path: Path) -> None:
    """The README's command on a task the policy was not trained on."""
    out = tmp_path / "task2"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "magaisil.evaluate",
            f"checkpoint={run_dir}",
            "task=task2",
            f"out_dir={out}",
            "episodes=2",
            "perturbed.starts=5",
            "seed=4",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    saved = check_outputs(out, 2)
    state = load_checkpoint(run_dir)
    run_id = state["mlflow_run_id"]
    assert proc.stdout.splitlines() == summary_lines("task2", saved, out, run_id)
    # the evaluation is in the evaluated run's MLflow record too, at the step its training ended on
    c = MlflowClient(state["config"]["mlflow"]["tracking_uri"])
    step = metrics_step(state)
    assert [(m.step, m.value) for m in c.get_metric_history(run_id, "eval.task2.success_rate")] == [
        (step, saved["success_rate"])
    ]
    returns = c.get_metric_history(run_id, "eval.task2.mean_eval_return.follower_0")
    assert [(m.step, m.value) for m in returns] == [(step, saved["mean_eval_return"]["follower_0"])]
    # beside the paper's test: 5 seeded starts within conf/evaluate.yaml's range, greedy and sampled
    perturbed = saved["perturbed"]
    assert (perturbed["starts"], perturbed["seed"], perturbed["range"]) == (5, 4, default_start_range())
    assert len(perturbed["start_poses"]) == 5
    for pose in perturbed["start_poses"]:
        assert abs(pose["leader_0"][1]) <= perturbed["range"]["lateral"]
        assert abs(pose["follower_0"][2]) <= perturbed["range"]["heading_deg"] + 1e-4
    for kind in ("greedy", "sampled"):
        m = perturbed[kind]
        assert len(m["episodes"]) == 5
        assert m["success_rate"] == pytest.approx(np.mean([e["success"] for e in m["episodes"]]))
        history = c.get_metric_history(run_id, f"eval.task2.perturbed_{kind}.success_rate")
        assert [(h.step, h.value) for h in history] == [(step, m["success_rate"])]
        leader = c.get_metric_history(run_id, f"eval.task2.perturbed_{kind}.mean_eval_return.leader_0")
        assert [(h.step, h.value) for h in leader] == [(step, m["mean_eval_return"]["leader_0"])]
    logged = {Path(a.path).name for a in c.list_artifacts(run_id, "eval/task2")}
    assert logged == {"metrics.json", *PLOTS}
    assert c.get_run(run_id).info.status == "FINISHED"  # evaluating a run does not reopen it
    # greedy and without disturbances, both episodes are the same one
    assert saved["episodes"][0] == {**saved["episodes"][1], "episode": 0}
    assert saved["success_rate"] == float(saved["episodes"][0]["end_reason"] == "success")


def summary_lines(task: str, m: dict, out: Path, run_id: str) -> list[str]:
    """The two lines evaluate prints, rebuilt from metrics.json and the evaluated run's MLflow id."""
    returns = ", ".join(f"{a} {r:.1f}" for a, r in m["mean_eval_return"].items())
    ends = [e["end_reason"] for e in m["episodes"]]
    ends_text = ", ".join(f"{r} x{ends.count(r)}" for r in dict.fromkeys(ends))
    p = m["perturbed"]
    greedy = ", ".join(f"{a} {r:.1f}" for a, r in p["greedy"]["mean_eval_return"].items())
    return [
        f"{task}: paper's test (1 start, greedy) success {m['success_rate']:.0%}, "
        f"mean eval return {returns}, ends {ends_text}; {p['starts']} perturbed starts: "
        f"greedy {p['greedy']['success_rate']:.0%}, "
        f"sampled {p['sampled']['success_rate']:.0%}, mean eval return (greedy) {greedy}",
        f"  metrics and {len(PLOTS)} plots in {out}; MLflow run {run_id} (eval/{task})",
    ]


def test_a_goal_two_steps_ahead_is_reached_by_any_policy(run_dir: Path, tmp_path: Path) -> None:
    """A scripted outcome: the leader starts at x=18 at 1.5 m/s, so a goal at x=20.5 is crossed at the
    second step whatever the rudder does (a turn costs < 0.1 m of arc in two steps)."""
    out = tmp_path / "near"
    metrics = evaluate(evaluate_cfg(run_dir, "task1", out, "task.goal=[20.5,0.0]", "reference=none"))
    assert metrics["success_rate"] == 1.0 and metrics["mean_length"] == 2.0
    assert [e["end_reason"] for e in metrics["episodes"]] == ["success"] * 3
    check_outputs(out, 3)


def test_an_existing_evaluation_is_only_replaced_with_overwrite(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """The same evaluation again (what ``make train`` ran, then the README's transfer line) is current: its
    numbers are printed and nothing is run or written; other settings or another checkpoint refuse, naming
    what differs; ``overwrite=true`` replaces it."""
    out = tmp_path / "again"
    near = ("task.goal=[20.5,0.0]", "episodes=1")
    first = evaluate(evaluate_cfg(run_dir, "task1", out, *near))
    assert first["trained_episodes"] == load_checkpoint(run_dir)["counters"]["episodes"]
    capsys.readouterr()
    files = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.iterdir()}
    assert evaluate(evaluate_cfg(run_dir, "task1", out, *near)) == json.loads(json.dumps(first))
    head, current = capsys.readouterr().out.splitlines()
    assert head == summary_lines("task1", first, out, "")[0]
    assert current == (
        f"  current: the evaluation in {out} is of this checkpoint ({first['trained_episodes']} episodes "
        "trained) with these settings, so it is not run again (overwrite=true runs it again)"
    )
    assert {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.iterdir()} == files
    with pytest.raises(
        FileExistsError,
        match=r"metrics.json already exists, an evaluation with other settings \(episodes: 1 -> 2\): "
        r"overwrite=true replaces it",
    ):
        evaluate(evaluate_cfg(run_dir, "task1", out, "task.goal=[20.5,0.0]", "episodes=2"))
    other = tmp_path / "other"
    shutil.copytree(run_dir, other, ignore=shutil.ignore_patterns("eval"))
    (other / "checkpoint.pt").write_bytes((other / "checkpoint.pt").read_bytes() + b"\0")  # another file
    with pytest.raises(FileExistsError, match=r"an evaluation of another checkpoint \(after \d+ episodes\)"):
        evaluate(evaluate_cfg(other, "task1", out, *near))
    assert {p: p.read_bytes() for p in out.iterdir()} == {p: b for p, (b, _) in files.items()}
    second = evaluate(
        evaluate_cfg(run_dir, "task1", out, "task.goal=[20.5,0.0]", "episodes=2", "overwrite=true")
    )
    assert len(first["episodes"]) == 1 and len(second["episodes"]) == 2
    assert json.loads((out / "metrics.json").read_text()) == json.loads(json.dumps(second))


def test_a_seed_batch_directory_names_its_runs(run_dir: Path, tmp_path: Path) -> None:
    batch = tmp_path / "batch"
    for seed in (0, 1, 10):
        (batch / f"seed{seed}").mkdir(parents=True)
        shutil.copy(run_dir / "checkpoint.pt", batch / f"seed{seed}" / "checkpoint.pt")
    with pytest.raises(FileNotFoundError) as err:
        evaluate(evaluate_cfg(batch, "task1", tmp_path / "out"))
    assert str(err.value) == (
        f"checkpoint={batch} is a seed batch, with no checkpoint of its own: evaluate each of its runs "
        f"(seed0, seed1, seed10), e.g. checkpoint={batch / 'seed0'}"
    )
    with pytest.raises(FileNotFoundError, match=r"checkpoint=.*nowhere: no checkpoint.pt there"):
        evaluate(evaluate_cfg(tmp_path / "nowhere", "task1", tmp_path / "out"))
    assert not (tmp_path / "out").exists()


def test_greedy_evaluation_is_deterministic(run_dir: Path) -> None:
    task = load_task("task2")
    first = evaluate_checkpoint(run_dir / "checkpoint.pt", task, episodes=3, seed=0)
    again = evaluate_checkpoint(run_dir / "checkpoint.pt", task, episodes=3, seed=7)
    for ep in first[1:] + again:  # parallel greedy episodes without disturbances are identical
        assert ep.end_reason == first[0].end_reason and ep.length == first[0].length
        for name, traj in ep.agents.items():
            ref = first[0].agents[name]
            np.testing.assert_array_equal(traj.actions, ref.actions)
            np.testing.assert_array_equal(traj.positions, ref.positions)
            np.testing.assert_array_equal(traj.eval_rewards, ref.eval_rewards)


def test_sampling_evaluation_differs_between_episodes(run_dir: Path) -> None:
    episodes = evaluate_checkpoint(run_dir, load_task("task1"), episodes=3, greedy=False, seed=0)
    actions = [ep.agents["leader_0"].actions for ep in episodes]
    assert any(len(a) != len(actions[0]) or not np.array_equal(a, actions[0]) for a in actions[1:])


def test_perturbed_starts_are_seeded_recorded_and_within_the_range(run_dir: Path) -> None:
    """The same starts (and sampled actions) on a rerun, others for another seed, each AUV's offset within
    the range (Task I starts on the x axis: an offset moves y and turns the heading), and a zero range is
    the paper's test bit for bit."""
    task, ckpt = load_task("task1"), run_dir / "checkpoint.pt"
    lateral, heading = default_start_range().values()
    runs = [
        evaluate_checkpoint(ckpt, task, episodes=6, greedy=False, seed=s, perturbed=True) for s in (0, 0, 1)
    ]
    first, rerun, other = (start_poses(r) for r in runs)
    assert first == rerun and first != other
    for a, b in zip(runs[0], runs[1], strict=True):
        for name in a.agents:
            np.testing.assert_array_equal(a.agents[name].actions, b.agents[name].actions)
    poses = np.array([[pose[a] for a in ("leader_0", "follower_0")] for pose in first + other])  # [12, 2, 3]
    np.testing.assert_array_equal(poses[..., 0], np.broadcast_to([18.0, 1.0], poses.shape[:2]))
    assert np.abs(poses[..., 1]).max() <= lateral and np.abs(poses[..., 2]).max() <= heading + 1e-4
    assert np.abs(poses[..., 1]).max() > lateral / 4  # spread out, not the paper's start
    assert len({tuple(p.ravel()) for p in poses}) == 12
    # the i-th episode is the first of the i-th environment: its start is that environment's first reset
    env = make_env("task1", num_envs=6, seed=0, start=default_start_range())
    env.reset()
    pos, head = env.core.position.numpy(), np.degrees(env.core.heading.numpy())
    assert [[pose[a] for a in ("leader_0", "follower_0")] for pose in first] == [
        [[*map(float, pos[b, i]), float(head[b, i])] for i in range(2)] for b in range(6)
    ]
    zero = {"lateral": 0.0, "heading_deg": 0.0}
    flat = evaluate_checkpoint(ckpt, task, episodes=2, seed=3, perturbed=True, start_range=zero)
    paper = evaluate_checkpoint(ckpt, task, episodes=2, seed=3)
    for a, b in zip(flat, paper, strict=True):
        for name in a.agents:
            np.testing.assert_array_equal(a.agents[name].positions, b.agents[name].positions)
            np.testing.assert_array_equal(a.agents[name].actions, b.agents[name].actions)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("perturbed.starts=-1", r"^perturbed.starts must be >= 0, got -1$"),
        ("perturbed.lateral=-2", r"^perturbed.lateral must be >= 0, got -2.0$"),
        ("perturbed.heading_deg=90", r"^perturbed.heading_deg must be in \[0, 90\), got 90.0$"),
    ],
)
def test_a_bad_perturbed_range_fails_naming_its_field(override: str, message: str, tmp_path: Path) -> None:
    from magaisil.config import validate_app

    with pytest.raises(ValueError, match=message):
        validate_app(evaluate_cfg(tmp_path, "task1", tmp_path / "out", override))


def test_a_sampled_evaluation_leaves_the_global_generator_alone(run_dir: Path) -> None:
    import torch

    state = torch.get_rng_state()
    evaluate_checkpoint(run_dir, load_task("task1"), episodes=2, greedy=False, seed=0)
    assert torch.equal(torch.get_rng_state(), state)


def test_the_reference_episode_is_of_the_model_evaluated_on() -> None:
    """``reference: auto`` draws the demonstration of the vehicle model the policy is tested on."""
    from magaisil.data.demos import demo_paths
    from magaisil.data.episode import load_episodes
    from magaisil.evaluate import reference_episode

    for dynamics in ("nomoto", "manoeuvring"):
        shipped = load_episodes(demo_paths("task1", "suboptimal", dynamics=dynamics)[1])[0]
        got = reference_episode("task1", "auto", dynamics)
        assert np.array_equal(got.agents["leader_0"].positions, shipped.agents["leader_0"].positions)
    nomoto, manoeuvring = (reference_episode("task1", "optimal", d) for d in ("nomoto", "manoeuvring"))
    assert not np.array_equal(nomoto.agents["leader_0"].positions, manoeuvring.agents["leader_0"].positions)
    assert reference_episode("task1", "none", "manoeuvring") is None
