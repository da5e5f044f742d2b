# @package _global_
# The paper's Task I comparison on this 2-core CPU (Results and Discussion): MAGAISIL from sub-optimal demos,
# MAGAIL from sub-optimal and from optimal demos, and the baselines GASIL, BC and IPPO (on the evaluation
# reward), 3 seeds each: 6 pairs (conf/combo/) x 3 seeds = 18 jobs, 2 at a time. Any launcher fits, e.g.
# hydra/launcher=basic (one at a time) or hydra/launcher=slurm; hydra.sweep.dir=... puts the sweep elsewhere.
#   python -m magaisil.train +experiment=paper && python -m magaisil.report outputs/sweeps/paper
# Budget: 800 episodes a job. The paper's MAGAISIL reaches the optimal demos' level after about 400 episodes;
# 1000 MAGAISIL episodes take ~245 s on one core here (benchmarks/train_speed.py), so the 9 rounds of 2
# parallel 800-episode jobs take ~30 min and the report's greedy evaluations a few more: under an hour.
# paper_full.yaml has the paper's longer budget.
defaults:
  - override /task: task1
  - override /hydra/launcher: parallel   # joblib, 2 jobs at once (conf/hydra/launcher/parallel.yaml)

episodes: 800
torch_threads: 1      # one core per job
progress: false       # parallel jobs' progress bars would overwrite each other; each job logs a summary
# The job's Hydra directory: every run of this sweep lives in the sweep dir, so two sweeps (another
# hydra.sweep.dir) never overwrite each other's checkpoints, and the report finds each run by its directory.
run_dir: ${hydra:runtime.output_dir}
mlflow:
  experiment: paper-task1

hydra:
  mode: MULTIRUN      # run_dir is the job's sweep directory, which only a multirun has
  sweep:
    dir: outputs/sweeps/paper
  sweeper:
    params:
      +combo: magaisil_suboptimal,magail_suboptimal,magail_optimal,gasil_suboptimal,bc_suboptimal,ippo_suboptimal
      seed: 0,1,2
