# joblib: the jobs of a sweep in parallel worker processes on this machine:
#   python -m magaisil.train --multirun hydra/launcher=parallel torch_threads=1 seed=0,1
defaults:
  - joblib

n_jobs: 2             # this 2-core machine: one job per core, each with torch_threads=1
