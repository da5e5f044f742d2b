# @package _global_
# A control row of the learned-judge workload study (conf/experiment/workload_learned.yaml): the
# 300-answer discriminator-selected budget WITHOUT the learned judge, the twin of the 300-answer learned row
# (the study's second target: at most 300 answers within the unlimited row's intervals). The label is the plain
# budget row's, as conf/experiment/workload.yaml would name it ("nolearned" only in the file name).
defaults:
  - override /algo: magaisil
  - override /demos: suboptimal
trainer:
  budget: 300
  selector: discriminator
label: magaisil-suboptimal-budget300-discriminator
