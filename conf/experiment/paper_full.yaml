# @package _global_
# conf/experiment/paper.yaml with the full budget, for a machine with more cores or a cluster:
#   python -m magaisil.train +experiment=paper_full hydra.launcher.n_jobs=18   # one core per job
#   python -m magaisil.train +experiment=paper_full hydra/launcher=slurm
#   python -m magaisil.report outputs/sweeps/paper_full
# The committed docs/results/paper_full/ is the claims at 30 seeds (paper_claims_full.yaml; docs/studies.md). Three rows, 10 seeds:
#   python -m magaisil.train +experiment=paper_full hydra.launcher.n_jobs=3 \
#       +combo=magaisil_suboptimal,magail_suboptimal,magail_optimal
# The claims at 30 seeds and 1500 episodes: conf/experiment/paper_claims_full.yaml.
# 1500 episodes a job: the window the paper sweep allows MAGAISIL from sub-optimal demos (paper.yaml runs 1000, sized for
# the 2-core machine); the longer budget shows whether every row stays where it settled.
defaults:
  - paper
  - _self_

episodes: 1500
mlflow:
  experiment: paper-task1-full

hydra:
  sweep:
    dir: outputs/sweeps/paper_full
