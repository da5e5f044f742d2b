"""Algorithm registry: ``algo.name`` in the config picks the class."""

from __future__ import annotations

from magaisil.algorithms.base import Algorithm
from magaisil.algorithms.bc import BC
from magaisil.algorithms.filtered_bc import FilteredBC
from magaisil.algorithms.gail import GASIL, MAGAIL, MAGAISIL
from magaisil.algorithms.ippo import IPPO

ALGORITHMS: dict[str, type[Algorithm]] = {
    cls.name: cls for cls in (MAGAIL, MAGAISIL, GASIL, BC, FilteredBC, IPPO)
}


def algorithm_class(name: str) -> type[Algorithm]:
    if name not in ALGORITHMS:
        raise ValueError(f"algo.name must be one of {sorted(ALGORITHMS)}, got {name!r}")
    return ALGORITHMS[name]


__all__ = ["ALGORITHMS", "Algorithm", "algorithm_class"]
