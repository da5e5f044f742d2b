# @package _global_
# One (algorithm, demonstrations) pair of the paper's comparison: the sweep of conf/experiment/paper.yaml lists
# the six pairs it runs, where algo=... demos=... would give every algorithm with every demonstration set.
defaults:
  - override /algo: magail
  - override /demos: suboptimal
