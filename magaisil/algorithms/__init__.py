"""Algorithm registry: ``algo.name`` in the config picks the class, and each class names its schema.

A new algorithm is one class (with ``name`` and ``config_class``), one schema dataclass and one YAML in a
config directory's ``algo/`` group; :func:`register_algorithm` makes the first two known to the registry and
to Hydra (README, "Adding an algorithm").
"""

from __future__ import annotations

from hydra.core.config_store import ConfigStore

from magaisil.algorithms.base import Algorithm
from magaisil.algorithms.bc import BC
from magaisil.algorithms.filtered_bc import FilteredBC
from magaisil.algorithms.gail import GASIL, MAGAIL, MAGAISIL
from magaisil.algorithms.ippo import IPPO
from magaisil.algorithms.seed import SeedSlot
from magaisil.config import ALGO_SCHEMAS

ALGORITHMS: dict[str, type[Algorithm]] = {
    cls.name: cls for cls in (MAGAIL, MAGAISIL, GASIL, BC, FilteredBC, IPPO)
}


def algorithm_class(name: str) -> type[Algorithm]:
    if name not in ALGORITHMS:
        raise ValueError(f"algo.name must be one of {sorted(ALGORITHMS)}, got {name!r}")
    return ALGORITHMS[name]


def register_algorithm(cls: type[Algorithm]) -> type[Algorithm]:
    """Register ``cls`` as ``cls.name`` and its schema as ``algo/<name>_schema`` (usable as a decorator)."""
    if cls.name in ALGORITHMS and ALGORITHMS[cls.name] is not cls:
        raise ValueError(f"algorithm name {cls.name!r} is taken by {ALGORITHMS[cls.name].__name__}")
    schema = cls.config_class
    if not (
        isinstance(schema, type) and hasattr(schema, "validate") and hasattr(schema, "__dataclass_fields__")
    ):
        raise TypeError(
            f"{cls.__name__}.config_class must be a config dataclass with validate(), got {schema!r}"
        )
    ALGORITHMS[cls.name] = cls
    ALGO_SCHEMAS[cls.name] = schema
    ConfigStore.instance().store(group="algo", name=f"{cls.name}_schema", node=schema)
    return cls


__all__ = ["ALGORITHMS", "Algorithm", "SeedSlot", "algorithm_class", "register_algorithm"]
