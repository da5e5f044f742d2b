# @package _global_
# A row of conf/experiment/paper.yaml: MAGAISIL from suboptimal demos with the bc_assist variant (conf/variant/bc_assist.yaml),
# a departure from the paper measured against the faithful row.
defaults:
  - /variant: bc_assist
  - override /algo: magaisil
  - override /demos: suboptimal
