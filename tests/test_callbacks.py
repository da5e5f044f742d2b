"""magaisil.callbacks, the pieces a callback decides with, on configs built here: a task file carrying a
shipped task's name, and the job's own config resolved before the job runs (or left to the job). The
callbacks in Hydra, refusing before anything is written: tests/test_train_app.py."""

from __future__ import annotations

import pytest
from omegaconf import DictConfig, OmegaConf

from magaisil.callbacks import check_task_name, job_config


def config(choice: str | None, name: str) -> DictConfig:
    hydra = {"runtime": {"choices": {"task": choice}}} if choice else {}
    return OmegaConf.create({"hydra": hydra, "task": {"name": name}})


def test_a_task_file_may_not_carry_a_shipped_tasks_name() -> None:
    with pytest.raises(
        ValueError, match=r"^task=mine: its file says name: task1, the name of conf/task/task1.yaml"
    ):
        check_task_name(config("mine", "task1"))
    check_task_name(config("task1", "task1"))  # the shipped task itself
    check_task_name(config("mine", "mine"))  # a name of its own
    check_task_name(config("mine", "my_pipe"))  # another name no shipped task has
    check_task_name(config(None, "task1"))  # no task chosen through the config group


def test_the_jobs_config_is_resolved_without_hydras_node() -> None:
    cfg = OmegaConf.create({"hydra": {"job": {"name": "train"}}, "episodes": 10, "budget": "${episodes}"})
    job = job_config(cfg)
    assert job is not None and OmegaConf.to_container(job) == {"episodes": 10, "budget": 10}
    assert "hydra" in cfg  # the callback's config is left as it was
    late = OmegaConf.create({"hydra": {}, "run_dir": "${hydra:runtime.output_dir}"})
    assert job_config(late) is None  # known once the job runs: the job checks it itself
