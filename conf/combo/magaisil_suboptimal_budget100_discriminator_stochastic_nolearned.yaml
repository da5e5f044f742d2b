# @package _global_
# A control noise row of the learned-judge workload study (conf/experiment/workload_learned.yaml):
# the 100-answer discriminator-selected budget with a B-Pref stochastic trainer (Lee et al. 2021): Bradley-
# Terry acceptance, beta 0.1 per return point, WITHOUT the learned judge (the twin of
# magaisil_suboptimal_budget100_discriminator_stochastic_learned; "nolearned" only in the file name).
defaults:
  - override /algo: magaisil
  - override /demos: suboptimal
trainer:
  budget: 100
  selector: discriminator
  beta: 0.1
label: magaisil-suboptimal-budget100-discriminator-stochastic
