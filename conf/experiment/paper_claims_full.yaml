# @package _global_
# conf/experiment/paper_claims.yaml at 1500 episodes (the window the paper sweep allows MAGAISIL from sub-optimal demos):
#   python -m magaisil.train +experiment=paper_claims_full && python -m magaisil.report outputs/sweeps/paper_claims_full
defaults:
  - paper_claims
  - _self_

episodes: 1500
mlflow:
  experiment: paper-task1-full

hydra:
  sweep:
    dir: outputs/sweeps/paper_claims_full
