# @package _global_
# An ablation row of the learned-judge workload study (conf/experiment/workload_learned.yaml):
# uncertainty queries only (PEBBLE's half, Lee et al. 2021): the learned judge decides nothing itself, it only
# sends the 100 questions to the offers its ensemble disagrees on most; the rest are not asked.
defaults:
  - /variant: learned_judge   # (before the overrides, as Hydra requires)
  - override /algo: magaisil
  - override /demos: suboptimal
trainer:
  budget: 100
  selector: discriminator
  learned:
    decide: false
label: magaisil-suboptimal-budget100-discriminator-learned-queries
