# @package _global_
# A row of the trainer-noise study (conf/experiment/paper.yaml): faithful MAGAISIL from sub-optimal demos with
# a B-Pref mistake: each answer flipped with probability 0.25 (Lee et al. 2021).
defaults:
  - override /algo: magaisil
  - override /demos: suboptimal
trainer:
  epsilon: 0.25
label: magaisil-suboptimal-eps0.25
