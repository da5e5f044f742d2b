# IPPO on the evaluation rewards, from scratch: the RL reference, which reads the reward the imitation
# learners never see (paper Sec. Evaluation Metrics defines it as the test metric).
defaults:
  - ippo_schema
  - /algo_parts/ppo@_here_
  - _self_
name: ippo
# Its own PPO settings, chosen by measurement: conf/experiment/ippo_tuning.yaml, GAE lambda
# {1.0, 0.95} x clip {0.09, 0.2}, 10 seeds x 1000 episodes a cell on Task I (docs/results/ippo_tuning/report.md).
# Only lambda 1.0 with clip 0.2 succeeds on every greedy test episode of Tasks I, II and III with all 10 seeds
# (100 / 100 / 100 %; the shared settings, clip 0.09, give 100 / 70 / 100 %), and its training success is 85 %
# against 71 %. Its Task I returns lie within the other cells' intervals: greedy 164.6 / 143.5, training IQM
# 164.5 / 144.8. The paper's clip 0.09 stays for the imitation learners, whose generator the paper states.
ppo:
  clip_epsilon: 0.2
