# @package _global_
# The paper's comparison with a second sub-optimal expert, the safe one (conf/expert/suboptimal_safe.yaml):
# conf/experiment/experts.yaml runs it beside the sub-optimal expert's rows.
defaults:
  - override /algo: magaisil
  - override /demos: suboptimal_safe
