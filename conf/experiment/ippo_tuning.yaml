# @package _global_
# IPPO's own PPO settings, chosen by measurement: the RL reference of the paper report,
# IPPO on the evaluation reward from scratch, over a grid of the two settings that the paper fixes for the
# imitation learners' generator but not for a from-scratch RL learner:
#   python -m magaisil.train +experiment=ippo_tuning && python -m magaisil.report outputs/sweeps/ippo_tuning
# - GAE lambda: the paper's 1.0 (Monte Carlo returns) against PPO's usual 0.95;
# - the clipping factor: the paper's 0.09 against PPO's usual 0.2.
# Each cell is ONE job of 10 seeds at 1000 episodes on Task I, two at a time; the report's greedy tests on
# Tasks I-III and its training success decide (conf/algo/ippo.yaml says which cell won and by how much).
defaults:
  - override /task: task1
  - override /algo: ippo
  - override /demos: suboptimal        # IPPO reads no demonstrations; they are the plots' reference only
  - override /hydra/launcher: parallel # joblib, 2 jobs at once (conf/hydra/launcher/parallel.yaml)

episodes: 1000
torch_threads: 1      # one core per job
progress: false       # parallel jobs' progress bars would overwrite each other; each job logs a summary
run_dir: ${hydra:runtime.output_dir}   # a batch's seeds write <job dir>/seed<k>
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
label: ippo-lambda${algo.ppo.lmbda}-clip${algo.ppo.clip_epsilon}
mlflow:
  experiment: ippo-tuning-task1

hydra:
  mode: MULTIRUN
  sweep:
    dir: outputs/sweeps/ippo_tuning
    subdir: ${task.name}/${label}
  sweeper:
    params:
      algo.ppo.lmbda: 1.0,0.95
      algo.ppo.clip_epsilon: 0.09,0.2
