"""Dataset names say what a recording holds, as run dirs do: the task and expert, and the vehicle model and
formation where they are not the default ones; the shipped datasets keep their names."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import magaisil.demos  # noqa: F401  (the recorder's config schema and its resolvers)
from magaisil import rundir
from magaisil.data.demos import DATASET_DIR, demo_paths
from magaisil.data.names import DEFAULT_DYNAMICS, DEFAULT_FOLLOWERS, dataset_name, record_command
from magaisil.envs.geometry import BUILTIN_TASKS, CONF_DIR


def test_the_defaults_are_the_worlds_and_the_run_dirs() -> None:
    env = OmegaConf.load(Path(CONF_DIR) / "env" / "default.yaml")
    assert (env.dynamics.model, env.num_followers) == (DEFAULT_DYNAMICS, DEFAULT_FOLLOWERS)
    assert (rundir.DEFAULT_DYNAMICS, rundir.DEFAULT_FOLLOWERS) == (DEFAULT_DYNAMICS, DEFAULT_FOLLOWERS)


@pytest.mark.parametrize(
    ("dynamics", "followers", "name"),
    [
        ("nomoto", 1, "task1_suboptimal"),
        ("manoeuvring", 1, "task1_suboptimal_manoeuvring"),
        ("nomoto", 2, "task1_suboptimal-2followers"),
        ("manoeuvring", 3, "task1_suboptimal_manoeuvring-3followers"),
    ],
)
def test_a_name_carries_the_model_and_formation_that_are_not_the_default(
    dynamics: str, followers: int, name: str
) -> None:
    assert dataset_name("task1", "suboptimal", dynamics, followers) == name
    assert demo_paths("task1", "suboptimal", dynamics=dynamics, followers=followers)[0] == DATASET_DIR / (
        name + ".pt"
    )


def test_every_shipped_dataset_keeps_its_name() -> None:
    shipped = [
        demo_paths(task, expert, dynamics=model)[0]
        for task in BUILTIN_TASKS
        for expert, models in (("optimal", 2), ("suboptimal", 2), ("suboptimal_safe", 1))
        for model in ("nomoto", "manoeuvring")[:models]
    ]
    assert sorted(p.name for p in shipped) == sorted(p.name for p in DATASET_DIR.glob("*.pt"))
    assert len(shipped) == 15 and all(p.is_file() for p in shipped)


def test_the_record_command_names_the_world() -> None:
    assert record_command("task1", "suboptimal") == "python -m magaisil.demos task=task1 expert=suboptimal"
    assert record_command("task2", "optimal", "manoeuvring", 2) == (
        "python -m magaisil.demos task=task2 env=manoeuvring expert=optimal_manoeuvring env.num_followers=2"
    )


@pytest.mark.parametrize(
    ("overrides", "out"),
    [
        ((), "task1_suboptimal.pt"),
        (("env.num_followers=2",), "task1_suboptimal-2followers.pt"),
        (("task=task2", "env=manoeuvring", "expert=optimal_manoeuvring"), "task2_optimal_manoeuvring.pt"),
    ],
)
def test_the_recorders_default_out_is_the_datasets_name(overrides: tuple[str, ...], out: str) -> None:
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("demos_app", overrides=list(overrides))
    assert cfg.out == f"outputs/datasets/{out}"
