# IPPO on the evaluation rewards, from scratch: the RL reference, which reads the reward the imitation
# learners never see (paper Sec. Evaluation Metrics defines it as the test metric).
defaults:
  - ippo_schema
  - /algo_parts/ppo@_here_
  - _self_
name: ippo
