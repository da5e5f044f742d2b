"""Building a job (magaisil.training.build): complete seed runs, one writer of config.yaml, a failed build
leaves its run directories free, a batch's seeds must share their configuration, and a SeedRun's state
survives its checkpoint (the resumed build holds what the fresh one saved)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf
from test_training_loop import assert_same_tensors, inside, make_cfg, new_root

from magaisil import rundir
from magaisil.data.rollout import EpisodeTracker
from magaisil.judges import OfferDesk
from magaisil.rundir import CLAIM, OutputExistsError, seed_configs
from magaisil.training import build
from magaisil.training.build import build_job, check_batch
from magaisil.training.checkpoint import CHECKPOINT_NAME
from magaisil.training.tracking import Tracker

PACKAGE = Path(rundir.__file__).parent


def test_a_built_job_has_complete_seed_runs_and_a_start_checkpoint(tmp_path: Path, empty_db: Path) -> None:
    root = new_root(tmp_path, empty_db)
    cfgs = seed_configs(make_cfg(root, "job", "seeds=[0,1]"))
    with inside(root):
        job = build_job(cfgs)
    try:
        assert [r.seed for r in job.runs] == [0, 1] and job.agents == ["leader_0", "follower_0"]
        for run, c in zip(job.runs, cfgs):
            assert isinstance(run.tracker, Tracker) and isinstance(run.episode_tracker, EpisodeTracker)
            assert isinstance(run.desk, OfferDesk) and run.judge is run.desk.judge  # MAGAISIL asks a judge
            assert run.generator is job.env.core.generators[run.index]
            assert run.training and run.status is None and run.logged_upto == -1
            assert (run.run_dir / CHECKPOINT_NAME).is_file()
            assert (run.run_dir / CLAIM).read_text() == OmegaConf.to_yaml(c, resolve=True)
    finally:
        job.collector.shutdown()
        for run in job.runs:
            run.end("KILLED")


def test_a_failed_build_leaves_its_run_directories_free(tmp_path: Path, empty_db: Path, monkeypatch) -> None:
    root = new_root(tmp_path, empty_db)

    def broken(*args, **kwargs):
        raise RuntimeError("no collector")

    monkeypatch.setattr(build, "Collector", broken)
    cfgs = seed_configs(make_cfg(root, "job", "seeds=[0,1]"))
    with inside(root), pytest.raises(RuntimeError, match="no collector"):
        build_job(cfgs)
    for c in cfgs:
        assert not (Path(c.run_dir) / CLAIM).exists()  # a new run may start there, no overwrite=true needed


def test_a_build_into_a_claimed_directory_refuses_before_anything_is_written(tmp_path: Path) -> None:
    cfg = make_cfg(tmp_path, "job")
    (tmp_path / "job").mkdir()
    (tmp_path / "job" / CLAIM).write_text("seed: 0\n")
    with pytest.raises(OutputExistsError, match="stopped before its first checkpoint"):
        build_job([cfg])
    assert not (tmp_path / "mlflow.db").exists()  # no MLflow run was opened


def test_the_seeds_of_a_batch_share_their_configuration(tmp_path: Path) -> None:
    a, b = seed_configs(make_cfg(tmp_path, "job", "seeds=[0,1]"))
    b.rollout_steps = 32
    with pytest.raises(ValueError, match="the seeds of a batch must share 'rollout_steps'; seed 1 differs"):
        check_batch([a, b])


def test_config_yaml_has_one_writer() -> None:
    """Only magaisil.rundir writes a run's config.yaml (its claim, and an extension's new budget)."""
    writers = []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text()
        if re.search(r"(CLAIM|config\.yaml\"?\)?)[^\n]*\.write_text|os\.open\([^\n]*CLAIM", text):
            writers.append(path.relative_to(PACKAGE).as_posix())
    assert writers == ["rundir.py"]


def test_a_seed_runs_state_survives_its_checkpoint(tmp_path: Path, empty_db: Path) -> None:
    """The start checkpoint of a fresh build, resumed: the same bookkeeping, store, MLflow run and env
    stream, and nothing of the algorithm's slice lost."""
    root = new_root(tmp_path, empty_db)
    cfg = make_cfg(root, "job")
    with inside(root):
        fresh = build_job(seed_configs(cfg))
        saved = fresh.runs[0].bookkeeping_state()
        algo = fresh.algorithm.seed_state_dict(0)
        start, reset = fresh.runs[0].env_generator, fresh.runs[0].generator.get_state()
        fresh.collector.shutdown()
        fresh.runs[0].end("KILLED")
        again = cfg.copy()
        again.resume = str(root / "job")
        resumed = build_job([again])
    try:
        run = resumed.runs[0]
        assert run.tracker.run_id == saved["mlflow_run_id"]
        state = run.bookkeeping_state()
        assert state.keys() == saved.keys()
        assert state.pop("config") == {**saved.pop("config"), "resume": str(root / "job")}
        for key in saved:
            assert_same_tensors(state[key], saved[key], key)
        assert_same_tensors(resumed.algorithm.seed_state_dict(0), algo, "algorithm")
        # the stream before the first reset is saved; the resumed build resets from it, as the fresh one did
        assert torch.equal(run.env_generator, start) and torch.equal(run.generator.get_state(), reset)
        assert run.training and run.episode_tracker.finished == 0
    finally:
        resumed.collector.shutdown()
        resumed.runs[0].end("KILLED")
