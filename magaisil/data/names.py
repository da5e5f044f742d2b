"""Dataset names: what a demonstration file holds is in its name, as a run's is in its run dir.

``<task>_<demos>`` for the default vehicle model and formation (the names of the shipped datasets),
``_<model>`` for another vehicle model (``task1_optimal_manoeuvring``) and ``-<N>followers`` for another
formation (``task1_suboptimal-2followers``, as ``magaisil.rundir.run_label`` marks run dirs), so two
recordings of different worlds never share a file. Cheap to import (no torch): the recorder's config names
its default output through the ``magaisil.dataset_name`` resolver before anything heavy loads.
"""

from __future__ import annotations

from typing import Any

from omegaconf import OmegaConf

# conf/env/default.yaml's vehicle model and formation: what a dataset name does not spell out
# (tests/test_data_names.py checks them against the file; magaisil.rundir's run labels use them too).
DEFAULT_DYNAMICS, DEFAULT_FOLLOWERS = "nomoto", 1


def formation_part(followers: Any) -> str:
    """What a name adds for a formation other than the default: ``2followers`` (empty for the pair)."""
    if followers in (None, "") or int(followers) == DEFAULT_FOLLOWERS:
        return ""
    return f"{int(followers)}followers"


def dataset_name(
    task: Any, demos: Any, dynamics: Any = DEFAULT_DYNAMICS, followers: Any = DEFAULT_FOLLOWERS
) -> str:
    """The file stem of ``demos`` demonstrations on ``task`` with this vehicle model and formation:
    ``${magaisil.dataset_name:${task.name},${expert.name},${env.dynamics.model},${env.num_followers}}``."""
    stem = f"{task}_{demos}"
    if dynamics not in (None, "", DEFAULT_DYNAMICS):
        stem += f"_{dynamics}"
    if formation_part(followers):
        stem += f"-{formation_part(followers)}"
    return stem


def record_command(
    task: Any, demos: Any, dynamics: Any = DEFAULT_DYNAMICS, followers: Any = DEFAULT_FOLLOWERS
) -> str:
    """The recorder's command that makes these demonstrations (what a missing or mismatched store's
    error names): another vehicle model records with its retuned expert, ``<demos>_<model>``."""
    args = [f"task={task}"]
    if dynamics in (None, "", DEFAULT_DYNAMICS):
        args.append(f"expert={demos}")
    else:
        args += [f"env={dynamics}", f"expert={demos}_{dynamics}"]
    if followers not in (None, "") and int(followers) != DEFAULT_FOLLOWERS:
        args.append(f"env.num_followers={int(followers)}")
    return "python -m magaisil.demos " + " ".join(args)


if not OmegaConf.has_resolver("magaisil.dataset_name"):
    OmegaConf.register_new_resolver("magaisil.dataset_name", dataset_name)
