"""Train: ``python -m magaisil.train task=task1 algo=magaisil demos=suboptimal seed=0``.

Sweeps: ``python -m magaisil.train --multirun algo=magaisil,magail demos=optimal,suboptimal seed=0,1,2``
(add ``hydra/launcher=joblib`` to run jobs in parallel, ``hydra/launcher=slurm`` for a cluster).
``resume=<run dir>`` continues a crashed job from its last checkpoint, in the same MLflow run. A run dir
that already holds a run is never reused by accident: the new run refuses (``overwrite=true`` replaces it).
A task file of your own: ``--config-dir DIR task=NAME`` for ``DIR/task/NAME.yaml`` (same in every app).
"""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from magaisil.cli import job, quiet_libraries, run_app
from magaisil.config import register_configs, typed_train_config
from magaisil.rundir import claim_run_dir, release_claim
from magaisil.training.checkpoint import CHECKPOINT_NAME, load_checkpoint

register_configs()
log = logging.getLogger(__name__)
CONF_DIR = str(Path(__file__).resolve().parents[1] / "conf")


def resolve_resume(cfg: DictConfig) -> DictConfig:
    """A resumed job runs the configuration it was started with; only ``stop_after_batches`` and
    ``progress`` may change. Merged into the schema so it stays typed (``validate_train`` needs that)."""
    if not cfg.resume:
        return cfg
    saved = typed_train_config(load_checkpoint(Path(cfg.resume) / CHECKPOINT_NAME)["config"])
    saved.resume = cfg.resume
    saved.stop_after_batches = cfg.stop_after_batches
    saved.progress = cfg.progress
    return saved


def train(cfg: DictConfig) -> dict:
    quiet_libraries(cfg.verbose, ("torchrl", "mlflow"))  # their INFO lines would break into the bar
    from magaisil.training.loop import TrainingLoop

    claim = None
    if not cfg.resume:  # before the loop creates its MLflow run: refuse, or claim the directory
        claim = claim_run_dir(cfg.run_dir, OmegaConf.to_yaml(cfg, resolve=True), cfg.overwrite)
    try:
        loop = TrainingLoop(resolve_resume(cfg))
    except BaseException:
        if claim is not None:
            release_claim(claim)
        raise
    result = loop.run()
    r = result["last50"]
    agents = [k.split("/")[1] for k in r if k.startswith("eval_return/")]
    log.info(
        "%s after %d episodes (%.0f s): %s; success %.2f. Run dir %s, MLflow %s (run %s)",
        result["status"],
        result["episodes"],
        result["wall_time_s"],
        ", ".join(f"{a} {r['eval_return/' + a]:.1f}" for a in agents),
        r["episode/success"],
        result["run_dir"],
        result["tracking_uri"],
        result["mlflow_run_id"],
    )
    return result


@hydra.main(config_path=CONF_DIR, config_name="train", version_base="1.3")
@job
def main(cfg: DictConfig) -> float:
    result = train(cfg)
    return float(sum(v for k, v in result["last50"].items() if k.startswith("eval_return/")))


if __name__ == "__main__":
    run_app(main, "magaisil.train")
