# @package _global_
# conf/experiment/paper.yaml with the full budget, for a machine with more cores or a cluster:
#   python -m magaisil.train +experiment=paper_full hydra.launcher.n_jobs=18   # one core per job
#   python -m magaisil.train +experiment=paper_full hydra/launcher=slurm
#   python -m magaisil.report outputs/sweeps/paper_full
# 1000 episodes a job (conf/train.yaml's default budget): the paper reports no total, but its MAGAISIL reaches
# the optimal demos' level after about 400 episodes and "stabilised afterwards"; 1000 shows 600 episodes of
# that plateau. On the 2-core machine this takes ~40 min more than paper.yaml, which is sized for it.
defaults:
  - paper
  - _self_

episodes: 1000
mlflow:
  experiment: paper-task1-full

hydra:
  sweep:
    dir: outputs/sweeps/paper_full
