"""Resume (magaisil.resume and the loop's closing): a finished run stays as it is, a budget extends on
request, changed overrides are refused by name, and a kill at the start or between the final checkpoint and
the run's end resumes into the uninterrupted run (same checkpoint, same MLflow history, no step twice)."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path
from typing import Any

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from test_training_loop import (
    BUDGET,
    assert_same_run,
    client,
    history,
    inside,
    make_cfg,
    new_root,
    run,
)

from magaisil.resume import ResumeError, changed_overrides, no_checkpoint_reason, plan_resume, requeued
from magaisil.rundir import OutputExistsError, refuse_existing_run
from magaisil.train import CONF_DIR, train
from magaisil.training import loop
from magaisil.training.checkpoint import load_checkpoint


class Killed(BaseException):
    """A ``kill -9`` stand-in: nothing of the run's own clean-up runs after it."""


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def mlflow_points(root: Path, run_id: str) -> dict[str, list[tuple[int, float]]]:
    c = client(root)
    return {k: history(c, run_id, k) for k in c.get_run(run_id).data.metrics}


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory: pytest.TempPathFactory, empty_db: Path) -> tuple[Path, dict[str, Any]]:
    root = new_root(tmp_path_factory.mktemp("uninterrupted"), empty_db)
    return root, run(root, "A")


def test_resume_of_a_finished_run_changes_nothing_and_episodes_extends_it(
    tmp_path: Path, empty_db: Path
) -> None:
    a = run(new_root(tmp_path, empty_db), "A")  # its own store: the saved config names it
    ckpt = tmp_path / "A" / "checkpoint.pt"
    state = load_checkpoint(ckpt)
    assert state["closed"] is True and state["counters"]["episodes"] >= BUDGET
    before, points = digest(ckpt), mlflow_points(tmp_path, a["mlflow_run_id"])
    end_time = client(tmp_path).get_run(a["mlflow_run_id"]).info.end_time

    again = run(tmp_path, "A", f"resume={tmp_path / 'A'}")
    assert again["status"] == "ALREADY_FINISHED" and again["episodes"] == a["episodes"]
    assert digest(ckpt) == before and mlflow_points(tmp_path, a["mlflow_run_id"]) == points
    r = client(tmp_path).get_run(a["mlflow_run_id"])
    assert r.info.status == "FINISHED" and r.info.end_time == end_time

    given = ["algo.ppo.lr=0.1", "seed=3", "progress=false", f"episodes={BUDGET}"]
    cfg = make_cfg(tmp_path, "A", f"resume={tmp_path / 'A'}", *given)
    with pytest.raises(ResumeError, match=r"algo\.ppo\.lr=0\.1, seed=3 would change it; only episodes"):
        plan_resume(cfg, given)
    with pytest.raises(ResumeError, match=f"episodes=4: run .* has already trained {a['episodes']} episodes"):
        plan_resume(make_cfg(tmp_path, "A", f"resume={tmp_path / 'A'}", "episodes=4"), ["episodes=4"])
    assert digest(ckpt) == before

    # `make train TRAIN_ARGS=resume=...` repeats the first command's `algo=magaisil`, whose run set keys
    # inside the group (tiny sizes): an override the run was started with is no change.
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        bare = compose("train", overrides=[f"resume={tmp_path / 'A'}", "algo=magaisil"])
    with pytest.raises(ResumeError, match=r"algo=magaisil would change it"):
        plan_resume(bare, ["algo=magaisil"])
    (tmp_path / "A" / ".hydra").mkdir()
    OmegaConf.save(
        OmegaConf.create(["algo=magaisil", "seed=0"]), tmp_path / "A" / ".hydra" / "overrides.yaml"
    )
    assert plan_resume(bare, ["algo=magaisil"]).finished
    with pytest.raises(ResumeError, match=r"algo=magail would change it"):
        plan_resume(bare, ["algo=magail"])

    budget = a["episodes"] + 8
    with inside(tmp_path):
        (extended,) = train(
            make_cfg(tmp_path, "A", f"resume={tmp_path / 'A'}", f"episodes={budget}"), [f"episodes={budget}"]
        )
    assert extended["status"] == "FINISHED" and extended["episodes"] >= budget
    assert extended["mlflow_run_id"] == a["mlflow_run_id"]
    c = client(tmp_path)
    steps = [s for s, _ in history(c, a["mlflow_run_id"], "episode.length")]  # at the frames they ended
    assert len(steps) == extended["episodes"] and steps == sorted(set(steps))  # none twice
    assert len(history(c, a["mlflow_run_id"], "time.wall_s")) == extended["batches"] > a["batches"]
    assert load_checkpoint(ckpt)["config"]["episodes"] == budget
    assert c.get_run(a["mlflow_run_id"]).info.status == "FINISHED"
    # params are immutable: the first budget stays there, the extension is a point of budget.episodes
    assert c.get_run(a["mlflow_run_id"]).data.params["episodes"] == str(BUDGET)
    assert history(c, a["mlflow_run_id"], "budget.episodes") == [(0, BUDGET), (a["frames"], budget)]


def test_a_kill_between_the_final_checkpoint_and_the_end_resumes_into_the_uninterrupted_run(
    uninterrupted: tuple[Path, dict[str, Any]], tmp_path: Path, empty_db: Path, monkeypatch
) -> None:
    root_a, a = uninterrupted
    root = new_root(tmp_path, empty_db)

    def killed(self, run) -> None:
        raise Killed

    monkeypatch.setattr(loop.TrainingLoop, "_finish", killed)  # the final plots: the run dies there
    with pytest.raises(Killed):
        run(root, "B")
    monkeypatch.undo()
    state = load_checkpoint(root / "B")
    assert state["closed"] is False and state["counters"]["batches"] == a["batches"]
    run_id = state["mlflow_run_id"]
    # a kill -9 there leaves the MLflow run RUNNING; the simulated one passes through the failure path
    assert client(root).get_run(run_id).info.status in ("RUNNING", "FAILED")

    b = run(root, "B", f"resume={root / 'B'}")
    assert b["status"] == "FINISHED"
    assert_same_run(root_a, a, root, b, "B")  # the same weights, store and MLflow curves, no step twice
    c = client(root)
    for metric in ("disc.loss_discriminator_leader", "ppo.loss_objective_leader"):
        assert history(c, run_id, metric) == history(client(root_a), a["mlflow_run_id"], metric), metric
    assert load_checkpoint(root / "B")["closed"] is True and c.get_run(run_id).info.status == "FINISHED"
    assert {"plots", "checkpoint"} <= {x.path for x in c.list_artifacts(run_id)}


def test_a_run_killed_right_after_it_started_resumes_from_its_start_checkpoint_exactly(
    uninterrupted: tuple[Path, dict[str, Any]], tmp_path: Path, empty_db: Path, monkeypatch
) -> None:
    root_a, a = uninterrupted
    root = new_root(tmp_path, empty_db)

    def killed(self, batch) -> None:
        raise Killed

    monkeypatch.setattr(loop.TrainingLoop, "_iteration", killed)  # dies in its first batch
    with pytest.raises(Killed):
        run(root, "B")
    monkeypatch.undo()
    assert load_checkpoint(root / "B")["counters"] == {
        "batches": 0,
        "episodes": 0,
        "frames": 0,
        "wall_time": 0.0,
    }
    with pytest.raises(OutputExistsError, match="resume="):  # a new run refuses, pointing at the resume
        refuse_existing_run(root / "B", overwrite=False)
    b = run(root, "B", f"resume={root / 'B'}")
    assert b["status"] == "FINISHED"
    assert_same_run(root_a, a, root, b, "B")


def test_a_directory_without_a_checkpoint_has_one_way_on(tmp_path: Path) -> None:
    """The refusal of a new run and that of a resume never point at each other."""
    assert no_checkpoint_reason(tmp_path / "nosuch") == f"resume={tmp_path / 'nosuch'}: no such run directory"
    (tmp_path / "config.yaml").write_text("seed: 0\n")  # claimed, killed before the start checkpoint
    reason = no_checkpoint_reason(tmp_path)
    assert "stopped before its first checkpoint" in reason and f"run_dir={tmp_path} overwrite=true" in reason
    with pytest.raises(OutputExistsError, match="stopped before its first checkpoint") as err:
        refuse_existing_run(tmp_path, overwrite=False)
    assert "resume=" not in str(err.value) and "overwrite=true" in str(err.value)


def test_changed_overrides_compare_values_not_spelling(tmp_path: Path) -> None:
    saved = make_cfg(tmp_path, "A")
    cfg = make_cfg(tmp_path, "A", "seed=0", "algo.ppo.lr=0.5")
    given = ["seed=0", "algo=magaisil", "algo.ppo.lr=0.5", "episodes=99", "device=cpu", "hydra.verbose=true"]
    assert changed_overrides(cfg, saved, given) == ["algo.ppo.lr=0.5"]
    assert changed_overrides(make_cfg(tmp_path, "A", "algo=magail"), saved, ["algo=magail"]) == [
        "algo=magail"
    ]


def test_a_requeued_slurm_job_resumes_its_own_run_dir(tmp_path: Path, empty_db: Path, monkeypatch) -> None:
    """submitit requeues a preempted job with its first command line; Slurm's SLURM_RESTART_COUNT tells it
    to continue the checkpoint in its run dir instead of refusing the directory."""
    root = new_root(tmp_path, empty_db)
    stopped = run(root, "B", "stop_after_batches=2")
    assert stopped["status"] == "KILLED"
    cfg = make_cfg(root, "B")
    assert not requeued(cfg)  # a fresh job
    monkeypatch.setenv("SLURM_RESTART_COUNT", "1")
    assert requeued(cfg) and not requeued(make_cfg(root, "elsewhere"))
    with inside(root):
        (again,) = train(cfg)
    assert again["status"] == "FINISHED" and again["mlflow_run_id"] == stopped["mlflow_run_id"]
    assert again["episodes"] >= BUDGET and again["batches"] > stopped["batches"]


# What docs/runs.md says a resume may be given besides the run itself; every other key of the training
# config, changed, is refused (a key added to resume.SAFE_ON_RESUME that is not one of these fails below).
DOCUMENTED_SAFE = {"episodes", "device", "progress", "verbose", "stop_after_batches", "resume", "run_dir"}
CHANGES = {
    "task": "task=task2",
    "env": "env=manoeuvring",
    "algo": "algo=magail",
    "demos": "demos=optimal",
    "trainer": "trainer.epsilon=0.5",
    "model": "model.hidden=[8]",
    "mlflow": "mlflow.experiment=other",
    "label": "label=other",
    "seed": "seed=3",
    "seeds": "seeds=[0,1]",
    "seed_batch_exact": "seed_batch_exact=false",
    "num_envs": "num_envs=2",
    "rollout_steps": "rollout_steps=8",
    "torch_threads": "torch_threads=2",
    "checkpoint_every": "checkpoint_every=7",
    "plot_every": "plot_every=7",
    "plot_dpi": "plot_dpi=50",
    "overwrite": "overwrite=true",
}


def test_every_key_but_the_documented_safe_ones_is_refused_on_resume(uninterrupted) -> None:
    """By behaviour, not by the list's wording: each top-level key of the training config, changed with
    resume=, is refused naming the override, unless docs/runs.md lets a resume change it."""
    root, _ = uninterrupted
    keys = set(make_cfg(root, "A").keys())
    assert keys == set(CHANGES) | DOCUMENTED_SAFE  # a new config key needs its case here
    for override in CHANGES.values():
        cfg = make_cfg(root, "A", f"resume={root / 'A'}", override)
        with pytest.raises(ResumeError, match=f"{re.escape(override)} would change it"):
            plan_resume(cfg, [override])
