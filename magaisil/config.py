"""Typed schemas of the Hydra apps, registered in Hydra's ConfigStore (BenchMARL style).

Values live in ``conf/``; the schemas give every field a type so Hydra rejects a typo or a wrongly
typed override before anything runs, and ``validate`` functions check the allowed values, naming the
field. ``task``, ``env`` and ``expert`` stay plain mappings here: their own loaders validate them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING


def check_choice(name: str, value: Any, allowed: list | tuple) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {list(allowed)}, got {value!r}")


def check_positive(name: str, value: float, strict: bool = True) -> None:
    if not (value > 0 if strict else value >= 0):
        raise ValueError(f"{name} must be {'>' if strict else '>='} 0, got {value!r}")


@dataclass
class DemosAppConfig:
    task: Any = MISSING
    env: Any = MISSING
    expert: Any = MISSING
    episodes: int = MISSING
    num_envs: int = MISSING
    seed: int = MISSING
    device: str = MISSING
    out: str | None = None
    plots: int = MISSING
    overwrite: bool = False  # replace an existing demonstration store


@dataclass
class PPOConfig:
    gamma: float = MISSING
    lmbda: float = MISSING
    clip_epsilon: float = MISSING
    entropy_coeff: float = MISSING
    critic_coeff: float = MISSING
    updates_per_episode: int = MISSING
    lr: float = MISSING
    max_grad_norm: float = MISSING
    normalize_advantage: bool = MISSING
    reward_scale: float = MISSING


@dataclass
class DiscriminatorConfig:
    updates_per_episode: int = MISSING
    batch_size: int = MISSING
    lr: float = MISSING
    hidden: list[int] = MISSING
    gradient_penalty: float = MISSING
    spectral_norm: bool = MISSING


@dataclass
class AlgoConfig:
    name: str = MISSING
    reward: str = MISSING  # discriminator | eval | none
    pool: bool = MISSING
    pool_capacity: int = MISSING
    self_imitation: str = MISSING  # none | judge | top_k
    top_k: int = MISSING
    bc_warmstart_steps: int = MISSING
    bc_on_swap_steps: int = MISSING
    bc_lr: float = MISSING
    bc_batch_size: int = MISSING
    ppo: PPOConfig = field(default_factory=PPOConfig)
    discriminator: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)


@dataclass
class ModelConfig:
    hidden: list[int] = MISSING
    share_followers: bool = MISSING


@dataclass
class DemosConfig:
    name: str = MISSING
    path: str | None = None


@dataclass
class MlflowConfig:
    tracking_uri: str = MISSING
    experiment: str | None = None
    run_name: str | None = None


@dataclass
class TrainConfig:
    task: Any = MISSING
    env: Any = MISSING
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    demos: DemosConfig = field(default_factory=DemosConfig)
    trainer: Any = MISSING
    model: ModelConfig = field(default_factory=ModelConfig)
    mlflow: MlflowConfig = field(default_factory=MlflowConfig)
    label: str = MISSING
    seed: int = MISSING
    episodes: int = MISSING
    num_envs: int = MISSING
    rollout_steps: int = MISSING
    device: str = MISSING
    torch_threads: int = MISSING
    checkpoint_every: int = MISSING
    plot_every: int = MISSING
    resume: str | None = None
    run_dir: str = MISSING
    progress: bool = MISSING
    stop_after_batches: int | None = None
    overwrite: bool = False  # replace a run already in run_dir (default: refuse)
    verbose: bool = False  # third-party INFO logs (torchrl, MLflow) on the console


@dataclass
class EvaluateConfig:
    checkpoint: str = MISSING
    task: Any = MISSING
    env: Any = None
    episodes: int = MISSING
    greedy: bool = MISSING
    reference: str | None = None
    out_dir: str | None = None
    device: str = MISSING
    seed: int = MISSING
    overwrite: bool = False  # replace an existing evaluation in out_dir


REWARDS = ("discriminator", "eval", "none")
SELF_IMITATION = ("none", "judge", "top_k")


def validate_train(cfg: TrainConfig) -> None:
    """Value checks Hydra's types cannot express; each error names the field."""
    a = cfg.algo
    check_choice("algo.reward", a.reward, REWARDS)
    check_choice("algo.self_imitation", a.self_imitation, SELF_IMITATION)
    if a.pool and a.self_imitation != "judge":
        raise ValueError("algo.pool=true needs algo.self_imitation=judge (the trainer fills the pool)")
    for name in ("episodes", "num_envs", "rollout_steps", "checkpoint_every", "torch_threads"):
        check_positive(name, getattr(cfg, name))
    check_positive("algo.pool_capacity", a.pool_capacity)
    check_positive("algo.top_k", a.top_k)
    check_positive("algo.ppo.updates_per_episode", a.ppo.updates_per_episode, strict=False)
    check_positive(
        "algo.discriminator.updates_per_episode", a.discriminator.updates_per_episode, strict=False
    )
    check_positive("algo.discriminator.batch_size", a.discriminator.batch_size)
    check_positive("algo.ppo.lr", a.ppo.lr)
    if not 0 < a.ppo.gamma <= 1 or not 0 <= a.ppo.lmbda <= 1:
        raise ValueError(
            f"algo.ppo.gamma must be in (0, 1] and algo.ppo.lmbda in [0, 1], got {a.ppo.gamma}, {a.ppo.lmbda}"
        )
    if not cfg.device.startswith(("cpu", "cuda")):
        raise ValueError(f"device must be 'cpu', 'cuda' or 'cuda:N', got {cfg.device!r}")


def register_configs() -> None:
    cs = ConfigStore.instance()
    cs.store(name="demos_schema", node=DemosAppConfig)
    cs.store(name="train_schema", node=TrainConfig)
    cs.store(name="evaluate_schema", node=EvaluateConfig)
