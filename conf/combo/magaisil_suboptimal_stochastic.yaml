# @package _global_
# A row of the trainer-noise study (conf/experiment/paper.yaml): faithful MAGAISIL from sub-optimal demos with
# a B-Pref stochastic trainer (Lee et al. 2021): accepts with the Bradley-Terry probability of the
# return difference, beta 0.1 per return point.
defaults:
  - override /algo: magaisil
  - override /demos: suboptimal
trainer:
  beta: 0.1
label: magaisil-suboptimal-stochastic
