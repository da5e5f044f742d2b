# @package _global_
# A noise row of the learned-judge workload study (conf/experiment/workload_learned.yaml): the
# 100-answer discriminator-selected budget with a B-Pref stochastic trainer (Lee et al. 2021): Bradley-Terry
# acceptance, beta 0.1 per return point, and the learned judge (conf/variant/learned_judge.yaml), which learns
# from those noisy answers and is audited against them.
defaults:
  - /variant: learned_judge   # (before the overrides, as Hydra requires)
  - override /algo: magaisil
  - override /demos: suboptimal
trainer:
  budget: 100
  selector: discriminator
  beta: 0.1
label: magaisil-suboptimal-budget100-discriminator-stochastic-learned
