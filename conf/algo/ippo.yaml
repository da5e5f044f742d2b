# IPPO on the evaluation rewards: a reference ceiling that reads the reward the imitation learners never see.
defaults:
  - magail
  - _self_
name: ippo
reward: eval
