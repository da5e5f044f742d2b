"""docs/extending.md's "An algorithm" example, run as written: one class, one schema, one YAML."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from magaisil.algorithms import ALGORITHMS, algorithm_class, register_algorithm
from magaisil.algorithms.ippo import IPPO
from magaisil.checks import check_positive
from magaisil.config import ALGO_SCHEMAS, IppoConfig, validate_train
from magaisil.train import CONF_DIR


@dataclass
class ScaledIppoConfig(IppoConfig):
    scale: float = 1.0

    def validate(self, at: str = "algo") -> None:
        super().validate(at)
        check_positive(f"{at}.scale", self.scale)


class ScaledIPPO(IPPO):
    """IPPO on the evaluation reward times a constant."""

    name: ClassVar[str] = "scaled_ippo"
    config_class: ClassVar[type] = ScaledIppoConfig

    def relabel(self, batch) -> None:
        super().relabel(batch)
        for g in self.groups:
            batch.set(("next", g, "reward"), batch.get(("next", g, "reward")) * self.algo.scale)


YAML = """\
defaults:
  - scaled_ippo_schema
  - /algo_parts/ppo@_here_
  - _self_
name: scaled_ippo
scale: 2.0
"""


@pytest.fixture
def registered():
    register_algorithm(ScaledIPPO)
    yield
    ALGORITHMS.pop("scaled_ippo", None)
    ALGO_SCHEMAS.pop("scaled_ippo", None)


def compose_with(config_dir: Path, *overrides: str):
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        return compose("train", overrides=[f"hydra.searchpath=[file://{config_dir}]", *overrides])


def test_a_new_algorithm_is_one_class_one_schema_one_yaml(registered, tmp_path: Path) -> None:
    (tmp_path / "algo").mkdir()
    (tmp_path / "algo" / "scaled_ippo.yaml").write_text(textwrap.dedent(YAML))
    cfg = compose_with(tmp_path, "algo=scaled_ippo")
    typed = OmegaConf.to_object(cfg)
    assert type(typed.algo) is ScaledIppoConfig and typed.algo.scale == 2.0
    assert typed.algo.ppo.clip_epsilon == 0.09  # the shared PPO values came along
    assert typed.label == "scaled_ippo-suboptimal"
    validate_train(typed)
    assert algorithm_class("scaled_ippo") is ScaledIPPO
    with pytest.raises(ValueError, match="algo.scale must be > 0, got -1.0"):
        validate_train(OmegaConf.to_object(compose_with(tmp_path, "algo=scaled_ippo", "algo.scale=-1")))
    with pytest.raises(ConfigCompositionException):
        compose_with(tmp_path, "algo=scaled_ippo", "algo.pool_capacity=3")


def test_registering_a_taken_name_or_a_bad_schema_fails() -> None:
    class Clash(IPPO):
        name: ClassVar[str] = "magail"
        config_class: ClassVar[type] = IppoConfig

    class NoSchema(IPPO):
        name: ClassVar[str] = "no_schema"
        config_class: ClassVar[type] = dict

    with pytest.raises(ValueError, match="'magail' is taken by MAGAIL"):
        register_algorithm(Clash)
    with pytest.raises(TypeError, match="config_class must be a config dataclass"):
        register_algorithm(NoSchema)
    assert "no_schema" not in ALGORITHMS
