# @package _global_
# A row of conf/experiment/paper.yaml: MAGAISIL from suboptimal demos with the bc_warmstart variant (conf/variant/bc_warmstart.yaml),
# a departure from the paper measured against the faithful row.
defaults:
  - /variant: bc_warmstart
  - override /algo: magaisil
  - override /demos: suboptimal
