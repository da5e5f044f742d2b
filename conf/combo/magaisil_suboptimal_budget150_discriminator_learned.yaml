# @package _global_
# A row of the learned-judge workload study (conf/experiment/workload_learned.yaml): the 150-answer
# discriminator-selected budget of magaisil_suboptimal_budget*_discriminator with the learned judge
# (conf/variant/learned_judge.yaml) deciding the offers it is sure about; the budget's questions go to the
# offers its ensemble disagrees on most once its models are ready, to the discriminator's picks before.
defaults:
  - /variant: learned_judge   # (before the overrides, as Hydra requires)
  - override /algo: magaisil
  - override /demos: suboptimal
trainer:
  budget: 150
  selector: discriminator
label: magaisil-suboptimal-budget150-discriminator-learned
