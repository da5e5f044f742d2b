# @package _global_
# A row of conf/experiment/paper.yaml: filtered BC (BC on the trainer-accepted pool, no PPO, no discriminator).
defaults:
  - override /algo: filtered_bc
  - override /demos: suboptimal
