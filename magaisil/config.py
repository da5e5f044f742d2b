"""Typed schemas of the Hydra apps, registered in Hydra's ConfigStore (BenchMARL style).

Values live in ``conf/``; the schemas give every field a type so Hydra rejects a typo or a wrongly
typed override before anything runs, and ``validate`` functions check the allowed values, naming the
field. ``task``, ``env`` and ``expert`` stay plain mappings here: their own loaders validate them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, OmegaConf

from magaisil.checks import (
    check_choice,
    check_closed,
    check_device,
    check_positive,
    check_range,
    check_sizes,
)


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
    # Not in the paper: the entropy coefficient ramps linearly from entropy_coeff to entropy_coeff_final
    # over the last part of each seed's budget, from the fraction entropy_anneal_from on (null: constant).
    entropy_coeff_final: float | None = None
    entropy_anneal_from: float = 0.0

    def validate(self, at: str) -> None:
        check_range(f"{at}.entropy_anneal_from", self.entropy_anneal_from, 0, 1, high_open=True)
        check_range(f"{at}.gamma", self.gamma, 0, 1, low_open=True)
        check_range(f"{at}.lmbda", self.lmbda, 0, 1)
        check_range(f"{at}.clip_epsilon", self.clip_epsilon, 0, 1, low_open=True, high_open=True)
        check_positive(f"{at}.entropy_coeff", self.entropy_coeff, strict=False)
        check_positive(f"{at}.critic_coeff", self.critic_coeff)
        check_positive(f"{at}.updates_per_episode", self.updates_per_episode, strict=False)
        check_positive(f"{at}.lr", self.lr)
        check_positive(f"{at}.max_grad_norm", self.max_grad_norm)
        check_positive(f"{at}.reward_scale", self.reward_scale)


@dataclass
class DiscriminatorConfig:
    updates_per_episode: int = MISSING
    batch_size: int = MISSING
    lr: float = MISSING
    hidden: list[int] = MISSING
    gradient_penalty: float = MISSING
    spectral_norm: bool = MISSING

    def validate(self, at: str) -> None:
        check_positive(f"{at}.updates_per_episode", self.updates_per_episode, strict=False)
        check_positive(f"{at}.batch_size", self.batch_size)
        check_positive(f"{at}.lr", self.lr)
        check_sizes(f"{at}.hidden", self.hidden)
        check_positive(f"{at}.gradient_penalty", self.gradient_penalty, strict=False)


# --- one schema per algorithm (BenchMARL style), registered in the Hydra group ``algo`` -------------------
# ``conf/algo/<name>.yaml`` starts from ``<name>_schema``, so a key the algorithm does not have fails naming
# it, and each class in ``magaisil.algorithms`` names its schema (``config_class``).


@dataclass
class AlgoConfig:
    """What every algorithm has: its registered name."""

    name: str = MISSING

    def validate(self, at: str = "algo") -> None:
        """Checks Hydra's types cannot express; each error names the field."""


@dataclass
class BehaviourCloningFields:
    """Supervised cross-entropy on demonstration pairs (not in MAGAIL/MAGAISIL as the paper states them)."""

    bc_warmstart_steps: int = MISSING
    bc_lr: float = MISSING
    bc_batch_size: int = MISSING

    def _validate_bc(self, at: str) -> None:
        check_positive(f"{at}.bc_warmstart_steps", self.bc_warmstart_steps, strict=False)
        check_positive(f"{at}.bc_lr", self.bc_lr)
        check_positive(f"{at}.bc_batch_size", self.bc_batch_size)


@dataclass
class IppoConfig(AlgoConfig):
    """IPPO on the evaluation reward: the RL reference (reads the privileged reward), from scratch."""

    ppo: PPOConfig = field(default_factory=PPOConfig)

    def validate(self, at: str = "algo") -> None:
        self.ppo.validate(f"{at}.ppo")


@dataclass
class MagailConfig(IppoConfig, BehaviourCloningFields):
    """IPPO rewarded by one GAIL discriminator per agent group (paper Eq. 5)."""

    bc_on_swap_steps: int = MISSING
    discriminator: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)

    def validate(self, at: str = "algo") -> None:
        super().validate(at)
        self._validate_bc(at)
        check_positive(f"{at}.bc_on_swap_steps", self.bc_on_swap_steps, strict=False)
        self.discriminator.validate(f"{at}.discriminator")


@dataclass
class MagaisilConfig(MagailConfig):
    """MAGAIL whose demonstrations are replaced by a pool of trainer-accepted pairs once it is full."""

    pool: bool = MISSING
    pool_capacity: int = MISSING

    def validate(self, at: str = "algo") -> None:
        super().validate(at)
        check_positive(f"{at}.pool_capacity", self.pool_capacity)


@dataclass
class GasilConfig(MagailConfig):
    """Self-imitation of the agent's own top-K episodes by the evaluation return."""

    top_k: int = MISSING

    def validate(self, at: str = "algo") -> None:
        super().validate(at)
        check_positive(f"{at}.top_k", self.top_k)


@dataclass
class BcConfig(AlgoConfig, BehaviourCloningFields):
    """Behaviour cloning on the demonstrations; rollouts only measure it."""

    updates_per_episode: int = MISSING

    def validate(self, at: str = "algo") -> None:
        self._validate_bc(at)
        check_positive(f"{at}.updates_per_episode", self.updates_per_episode)


@dataclass
class FilteredBcConfig(BcConfig):
    """BC whose store the trainer-accepted pool swaps, as in MAGAISIL: no PPO, no discriminator."""

    bc_on_swap_steps: int = MISSING
    pool: bool = MISSING
    pool_capacity: int = MISSING

    def validate(self, at: str = "algo") -> None:
        super().validate(at)
        check_positive(f"{at}.bc_on_swap_steps", self.bc_on_swap_steps, strict=False)
        check_positive(f"{at}.pool_capacity", self.pool_capacity)


ALGO_SCHEMAS: dict[str, type[AlgoConfig]] = {
    "magail": MagailConfig,
    "magaisil": MagaisilConfig,
    "gasil": GasilConfig,
    "bc": BcConfig,
    "filtered_bc": FilteredBcConfig,
    "ippo": IppoConfig,
}


@dataclass
class ModelConfig:
    hidden: list[int] = MISSING
    share_followers: bool = MISSING


@dataclass
class DemosConfig:
    name: str = MISSING
    path: str | None = None
    dynamics: str | None = None  # null: the env's own; another model's name: a transfer study


@dataclass
class MlflowConfig:
    tracking_uri: str = MISSING
    experiment: str | None = None
    run_name: str | None = None


@dataclass
class TrainConfig:
    task: Any = MISSING
    env: Any = MISSING
    algo: Any = MISSING  # one of ALGO_SCHEMAS, chosen by the algo group
    demos: DemosConfig = field(default_factory=DemosConfig)
    trainer: Any = MISSING
    model: ModelConfig = field(default_factory=ModelConfig)
    mlflow: MlflowConfig = field(default_factory=MlflowConfig)
    label: str = MISSING
    seed: int = MISSING
    seeds: list[int] | None = None  # a seed batch in one process (magaisil.seeding); seed is sugar for [seed]
    # true: each seed of a batch is bitwise its solo run (magaisil.seeding); false: the vmapped, padded path,
    # whose runs are NOT solo-reproducible. The default reads configs saved before the field.
    seed_batch_exact: bool = True
    episodes: int = MISSING
    num_envs: int = MISSING
    rollout_steps: int = MISSING
    device: str = MISSING
    torch_threads: int = MISSING
    checkpoint_every: int = MISSING
    plot_every: int = MISSING
    plot_dpi: int = 100  # conf/train.yaml sets it; the default reads configs saved before the field
    resume: str | None = None
    run_dir: str = MISSING
    progress: bool = MISSING
    stop_after_batches: int | None = None
    overwrite: bool = False  # replace a run already in run_dir (default: refuse)
    verbose: bool = False  # third-party INFO logs (torchrl, MLflow) on the console


@dataclass
class PerturbedStartsConfig:
    starts: int = MISSING  # K seeded starts beside the paper's test (0: none)
    lateral: float = MISSING  # m
    heading_deg: float = MISSING  # deg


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
    perturbed: PerturbedStartsConfig = field(default_factory=PerturbedStartsConfig)


def validate_train(cfg: TrainConfig) -> None:
    """Value checks Hydra's types cannot express; each error names the field and the allowed values."""
    check_closed(cfg)
    cfg.algo.validate("algo")
    for name in ("episodes", "num_envs", "rollout_steps", "checkpoint_every", "torch_threads"):
        check_positive(name, getattr(cfg, name))
    check_positive("plot_every", cfg.plot_every, strict=False)
    check_positive("plot_dpi", cfg.plot_dpi)
    if cfg.stop_after_batches is not None:
        check_positive("stop_after_batches", cfg.stop_after_batches)
    check_sizes("model.hidden", cfg.model.hidden)
    check_positive("seed", cfg.seed, strict=False)
    check_seeds(cfg.seeds)
    if cfg.seeds is not None:
        seeds = list(cfg.seeds)
        if cfg.seed != seeds[0]:  # conf/train.yaml: seed follows seeds; one given against the other
            raise ValueError(
                f"seed={cfg.seed} and seeds={seeds} disagree: give a batch as seeds=[...], one run as seed=N"
            )
        judge = (
            cfg.trainer.get("name") if isinstance(cfg.trainer, dict) else getattr(cfg.trainer, "name", None)
        )
        if len(seeds) > 1 and judge not in (None, "simulated"):
            raise ValueError(
                f"seeds: a batch of {len(seeds)} seeds needs trainer=simulated (a person judges one run at a "
                f"time), got trainer={judge}"
            )
    check_device(cfg.device)  # last: the only check that may import torch


def check_seeds(seeds: list[int] | None) -> None:
    if seeds is not None and (not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0):
        raise ValueError(f"seeds must be a non-empty list of distinct ints >= 0, got {list(seeds)}")


def validate_demos(cfg: DemosAppConfig) -> None:
    """The recorder's value checks, before torch and the world load (a recording takes minutes)."""
    check_closed(cfg)
    check_positive("episodes", cfg.episodes)
    check_positive("num_envs", cfg.num_envs)
    check_positive("plots", cfg.plots, strict=False)
    check_positive("seed", cfg.seed, strict=False)
    check_device(cfg.device)  # last: the only check that may import torch


def validate_evaluate(cfg: EvaluateConfig) -> None:
    """The evaluator's value checks; the checkpoint and the task are checked by their loaders."""
    check_closed(cfg)
    check_positive("episodes", cfg.episodes)
    check_positive("seed", cfg.seed, strict=False)
    check_positive("perturbed.starts", cfg.perturbed.starts, strict=False)
    check_positive("perturbed.lateral", cfg.perturbed.lateral, strict=False)
    check_range("perturbed.heading_deg", cfg.perturbed.heading_deg, 0, 90, high_open=True)
    check_device(cfg.device)


def validate_app(cfg: Any) -> None:
    """An app's composed config checked against its schema (closed) and its values, each error naming the
    field: what every app's job runs first (:func:`magaisil.cli.job`)."""
    from omegaconf import DictConfig

    if isinstance(cfg, DictConfig):
        missing = sorted(OmegaConf.missing_keys(cfg))
        if missing:
            raise ValueError(f"{missing[0]} is required: give {missing[0]}=...")
    obj = OmegaConf.to_object(cfg) if isinstance(cfg, DictConfig) else cfg
    check = {TrainConfig: validate_train, DemosAppConfig: validate_demos, EvaluateConfig: validate_evaluate}
    check.get(type(obj), check_closed)(obj)


def typed_train_config(saved: dict) -> Any:
    """A saved (plain) training config merged back into its schemas, the algorithm's included: a resumed
    job's config is then typed and validated exactly as a freshly composed one."""
    name = saved["algo"]["name"]
    check_choice("algo.name", name, list(ALGO_SCHEMAS))
    typed = OmegaConf.structured(TrainConfig)
    typed.algo = OmegaConf.structured(ALGO_SCHEMAS[name])
    return OmegaConf.merge(typed, saved)


def register_configs() -> None:
    cs = ConfigStore.instance()
    cs.store(name="demos_schema", node=DemosAppConfig)
    cs.store(name="train_schema", node=TrainConfig)
    for name, schema in ALGO_SCHEMAS.items():
        cs.store(group="algo", name=f"{name}_schema", node=schema)
    cs.store(name="evaluate_schema", node=EvaluateConfig)
