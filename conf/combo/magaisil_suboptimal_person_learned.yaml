# @package _global_
# A person's judging session with the learned judge: as magaisil_suboptimal_person (faithful
# MAGAISIL from sub-optimal demos, the review page, four episodes on screen, training waiting for the person),
# with conf/variant/learned_judge.yaml deciding the offers it is sure about and a budget of 100 questions per
# run (about 7 minutes of a person at 4 s an answer); its audits are among those 100.
defaults:
  - /variant: learned_judge   # (before the overrides, as Hydra requires)
  - override /algo: magaisil
  - override /demos: suboptimal
  - override /trainer: browser
trainer:
  budget: 100
  selector: discriminator   # until its models are ready, the questions go where the discriminator points
  on_full: wait
  show_at_once: 4
label: magaisil-suboptimal-person-learned
