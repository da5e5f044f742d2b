"""Train: ``python -m magaisil.train task=task1 algo=magaisil demos=suboptimal seed=0``.

Sweeps: ``python -m magaisil.train --multirun algo=magaisil,magail demos=optimal,suboptimal seed=0,1,2``
(add ``hydra/launcher=joblib`` to run jobs in parallel, ``hydra/launcher=slurm`` for a cluster).
``resume=<run dir>`` continues a crashed job from its last checkpoint, in the same MLflow run.
"""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from omegaconf import DictConfig

from magaisil.config import register_configs, typed_train_config
from magaisil.training.checkpoint import CHECKPOINT_NAME, load_checkpoint

register_configs()
logging.getLogger("torchrl").setLevel(logging.WARNING)  # its INFO lines drown the progress bar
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
    from magaisil.training.loop import TrainingLoop

    result = TrainingLoop(resolve_resume(cfg)).run()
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
def main(cfg: DictConfig) -> float:
    result = train(cfg)
    return float(sum(v for k, v in result["last50"].items() if k.startswith("eval_return/")))


if __name__ == "__main__":
    main()
