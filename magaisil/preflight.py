"""The checks of a fresh training job that need the world's own loaders, run before anything is created.

:func:`magaisil.config.validate_train` checks the schema's values without torch; what it cannot see (the env
and task values, the trainer's arguments, the demonstrations file) is checked by the code that uses it
(:func:`magaisil.envs.config.env_config`, :func:`magaisil.envs.geometry.task_from_dict`, the judge's own
constructor and the offer desk's policy, :func:`magaisil.demos.locate_store`). This module only calls
them, from the training app's Hydra callback and from :func:`magaisil.train.train`, so that a bad value
fails in one line before a run dir, a file or an MLflow run exists, and before ``overwrite=true`` touches
the old run.
"""

from __future__ import annotations

import inspect
import io
from typing import Any

from omegaconf import DictConfig, OmegaConf


def check_world(cfg: DictConfig) -> None:
    """The env's and the task's values, by their loaders (each error names its field); an app's config
    without an env (the evaluator's default: the checkpoint's) checks its task only."""
    from magaisil.envs.config import env_config
    from magaisil.envs.geometry import task_from_dict

    if cfg.get("env") is not None:
        env_config(OmegaConf.to_container(cfg.env, resolve=True))
    if cfg.get("task") is not None:
        task_from_dict(OmegaConf.to_container(cfg.task, resolve=True), f"task {cfg.task.get('name')}")


def check_trainer(trainer: Any, seed: int = 0) -> None:
    """The trainer's arguments, by the offer desk's policy and by the judge's constructor (a judge built
    without its decision log, on streams of its own, and closed at once: no file, no prompt, no stdin)."""
    from magaisil.judges import JUDGES, make_judge, split_trainer_config

    args = OmegaConf.to_container(trainer, resolve=True) if OmegaConf.is_config(trainer) else dict(trainer)
    _policy, args = split_trainer_config(args)
    args["decision_log"] = None
    if "seed" in args:
        args["seed"] = seed
    name = args.pop("name", None)
    params = inspect.signature(JUDGES[name].__init__).parameters if name in JUDGES else {}
    check = getattr(JUDGES.get(name), "check_arguments", None)
    if check is not None:  # a judge whose constructor binds a port (the review page) checks without it
        check(**args)
        return
    if "input_stream" in params:
        args |= {"input_stream": io.StringIO(), "output_stream": io.StringIO()}
    make_judge(name, **args).close()


def check_fresh_job(cfg: DictConfig, demos: bool = True) -> None:
    """Every check of a fresh job's settings beyond the schema's: the world, the trainer, and (``demos``)
    the demonstrations file (readable, and of the run's task, vehicle model and formation)."""
    check_world(cfg)
    check_trainer(cfg.trainer, int(cfg.seed))
    if demos:
        from magaisil.demos import locate_store

        locate_store(cfg)
