"""Config validation: typos and bad values fail before anything runs, naming the field; paper defaults."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import DictConfig, OmegaConf

from magaisil.config import TrainConfig, validate_train
from magaisil.train import CONF_DIR

ALGOS = ("magaisil", "magail", "gasil", "bc", "ippo")


def compose_train(*overrides: str) -> DictConfig:
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        return compose("train", overrides=list(overrides))


def validated(*overrides: str) -> TrainConfig:
    cfg = OmegaConf.to_object(compose_train(*overrides))
    assert isinstance(cfg, TrainConfig)
    validate_train(cfg)
    return cfg


def composition_error(*overrides: str) -> str:
    """Hydra's message plus its cause's (the cause names the schema and the full key)."""
    with pytest.raises(ConfigCompositionException) as info:
        compose_train(*overrides)
    return f"{info.value} | {info.value.__cause__}"


def test_unknown_key_is_rejected_naming_it() -> None:
    message = composition_error("algo.ppo.gama=0.9")
    assert "algo.ppo.gama" in message
    assert "Key 'gama' not in 'PPOConfig'" in message


def test_unknown_top_level_key_is_rejected() -> None:
    assert "Key 'episode' not in 'TrainConfig'" in composition_error("episode=10")


def test_wrong_type_is_rejected_naming_the_field() -> None:
    message = composition_error("episodes=abc")
    assert "episodes" in message
    assert "could not be converted to Integer" in message


def test_wrong_nested_type_is_rejected() -> None:
    message = composition_error("algo.discriminator.batch_size=1.5")
    assert "algo.discriminator.batch_size" in message


@pytest.mark.parametrize(
    ("overrides", "field", "detail"),
    [
        (["algo.reward=foo"], "algo.reward", "['discriminator', 'eval', 'none'], got 'foo'"),
        (["algo.self_imitation=best"], "algo.self_imitation", "['none', 'judge', 'top_k'], got 'best'"),
        (["num_envs=0"], "num_envs", "must be > 0, got 0"),
        (["episodes=-5"], "episodes", "must be > 0, got -5"),
        (["rollout_steps=0"], "rollout_steps", "must be > 0"),
        (["device=tpu"], "device", "got 'tpu'"),
        (["algo.pool=true", "algo.self_imitation=none"], "algo.pool=true", "algo.self_imitation=judge"),
        (["algo.ppo.gamma=1.5"], "algo.ppo.gamma", "(0, 1]"),
        (["algo.ppo.lmbda=-0.1"], "algo.ppo.lmbda", "[0, 1]"),
        (["algo.pool_capacity=0"], "algo.pool_capacity", "must be > 0"),
        (["algo.ppo.updates_per_episode=-1"], "algo.ppo.updates_per_episode", "must be >= 0"),
    ],
)
def test_bad_values_name_the_field(overrides: list[str], field: str, detail: str) -> None:
    with pytest.raises(ValueError) as info:
        validated(*overrides)
    assert field in str(info.value)
    assert detail in str(info.value)


def test_pool_with_judge_is_valid_and_magail_pool_off_is_valid() -> None:
    validated("algo=magaisil")
    validated("algo=magail", "algo.pool=false", "algo.self_imitation=none")


@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.parametrize("demos", ["optimal", "suboptimal"])
def test_every_algorithm_composes_with_both_demo_sets(algo: str, demos: str) -> None:
    cfg = validated(f"algo={algo}", f"demos={demos}")
    assert cfg.algo.name == algo
    assert cfg.demos.name == demos


def test_algorithm_variants_set_their_distinguishing_values() -> None:
    expect = {
        "magaisil": {"reward": "discriminator", "pool": True, "self_imitation": "judge"},
        "magail": {"reward": "discriminator", "pool": False, "self_imitation": "none"},
        "gasil": {"reward": "discriminator", "pool": False, "self_imitation": "top_k", "top_k": 10},
        "bc": {"reward": "none", "pool": False, "self_imitation": "none"},
        "ippo": {"reward": "eval", "pool": False, "self_imitation": "none"},
    }
    for algo, values in expect.items():
        cfg = compose_train(f"algo={algo}")
        assert {k: cfg.algo[k] for k in values} == values, algo


def test_paper_values_are_the_defaults() -> None:
    cfg = validated()
    ppo, disc = cfg.algo.ppo, cfg.algo.discriminator
    assert cfg.algo.name == "magaisil"
    assert cfg.demos.name == "suboptimal"
    assert cfg.task["name"] == "task1"
    assert ppo.gamma == 0.99
    assert ppo.clip_epsilon == 0.09
    assert ppo.lmbda == 1.0
    assert ppo.updates_per_episode == 9
    assert disc.updates_per_episode == 3
    assert disc.batch_size == 256
    assert cfg.algo.pool_capacity == 2000
    assert cfg.episodes == 1000


def test_schema_types_are_enforced_on_values() -> None:
    cfg = compose_train("episodes=12", "algo.ppo.gamma=0.9", "progress=false")
    assert cfg.episodes == 12 and isinstance(cfg.episodes, int)
    assert cfg.algo.ppo.gamma == pytest.approx(0.9)
    assert cfg.progress is False
