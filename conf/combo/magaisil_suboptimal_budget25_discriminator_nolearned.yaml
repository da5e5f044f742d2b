# @package _global_
# A control row of the learned-judge workload study (conf/experiment/workload_learned.yaml): the
# 25-answer discriminator-selected budget WITHOUT the learned judge, the budget the committed workload sweep
# (50, 150, 500) lacks, so that every learned row has its twin. The label is the plain budget row's, as
# conf/experiment/workload.yaml would name it ("nolearned" only in the file name).
defaults:
  - override /algo: magaisil
  - override /demos: suboptimal
trainer:
  budget: 25
  selector: discriminator
label: magaisil-suboptimal-budget25-discriminator
