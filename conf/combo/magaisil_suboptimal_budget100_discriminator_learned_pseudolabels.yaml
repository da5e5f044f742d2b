# @package _global_
# An ablation row of the learned-judge workload study (conf/experiment/workload_learned.yaml):
# pseudo-labels only (SURF's half, Park et al. 2022): the learned judge decides the offers it is sure about,
# but the 100 questions keep going where the discriminator selector points, never to its uncertain offers.
defaults:
  - /variant: learned_judge   # (before the overrides, as Hydra requires)
  - override /algo: magaisil
  - override /demos: suboptimal
trainer:
  budget: 100
  selector: discriminator
  learned:
    query: selector
label: magaisil-suboptimal-budget100-discriminator-learned-pseudolabels
