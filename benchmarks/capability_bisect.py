"""A bisection of the AVX2-vs-default difference: train with the sector sonar computed in float64 (rounded
once to float32), to compare
run's 10-seed mean with plain runs under each CPU capability. Experiment only (it monkeypatches the caster)::

    ATEN_CPU_CAPABILITY=default PYTHONPATH=. python benchmarks/capability_bisect.py task=task1 algo=magaisil \
        demos=suboptimal trainer=simulated 'seeds=[0,1,2,3,4,5,6,7,8,9]' episodes=1000 torch_threads=1 \
        progress=false plot_every=0 run_dir=/tmp/f64sonar mlflow.tracking_uri=sqlite:////tmp/f64sonar.db

Any ``magaisil.train`` override works (``resume=...`` too). The readings are then (almost always) correctly
rounded ones whatever the capability; the hull check's distances stay float32.
"""

from __future__ import annotations

import sys

import torch

from magaisil.envs import sonar

_init, _readings = sonar.SectorCaster.__init__, sonar.SectorCaster.readings


def _f64_init(self, segments, spec, prune_above: int = 2048) -> None:
    _init(self, segments, spec, prune_above)
    segs = segments if isinstance(segments, sonar.Segments) else sonar.Segments(segments)
    if segs.segments.dtype == torch.float32:
        self._f64 = sonar.SectorCaster(segs.segments.double(), spec, prune_above)


def _f64_readings(self, position, heading, prox=None):
    f64 = getattr(self, "_f64", None)
    if f64 is None:
        return _readings(self, position, heading, prox)
    return _readings(f64, position.double(), heading.double(), None).float()


if __name__ == "__main__":
    sonar.SectorCaster.__init__, sonar.SectorCaster.readings = _f64_init, _f64_readings
    from magaisil.train import main

    sys.argv[0] = "magaisil.train"
    main()
