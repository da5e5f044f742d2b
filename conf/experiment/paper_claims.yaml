# @package _global_
# The paper's claims at 30 seeds: its three faithful rows and filtered BC, each as three 10-seed jobs
# (seeds 0-9, 10-19, 20-29), plus a fourth of the ten held-out seeds 30-39, 1000 episodes,
# two jobs at a time (~75 min for the 30 seeds on this 2-core CPU, ~100 min with the held-out ten):
#   python -m magaisil.train +experiment=paper_claims && python -m magaisil.report outputs/sweeps/paper_claims
# conf/experiment/paper.yaml's settings; the report's replication protocol (conf/report/replication.yaml,
# which names the held-out seeds 30-39 before anything runs; seed 0, the tuning seed, is never among them)
# judges each claim on the 30 main seeds, on their halves 0-14 and 15-29, and on the held-out ten apart. Why
# 30: at 10 seeds a claim that sits near its threshold flips with a fresh set of seeds;
# python -m magaisil.report.coverage gives the seeds each needs.
defaults:
  - paper
  - _self_

mlflow:
  experiment: paper-task1

hydra:
  sweep:
    dir: outputs/sweeps/paper_claims
    subdir: ${task.name}/${label}/seeds${seed}   # seed: the job's first seed (conf/train.yaml)
  sweeper:
    params:
      +combo: magaisil_suboptimal,magail_optimal,magail_suboptimal,filtered_bc_suboptimal
      seeds: "[0,1,2,3,4,5,6,7,8,9],[10,11,12,13,14,15,16,17,18,19],[20,21,22,23,24,25,26,27,28,29],[30,31,32,33,34,35,36,37,38,39]"
