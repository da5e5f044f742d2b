# @package _global_
# The paper's Task I comparison and its ablations, on this 2-core CPU (Results and Discussion):
#   python -m magaisil.train +experiment=paper && python -m magaisil.report outputs/sweeps/paper
# Rows (conf/combo/, each a label the report groups by), each ONE job training its 10 seeds as a seed batch
# (seeds=[...], magaisil/seeding.py), two jobs at a time:
# - the paper's three, faithful (no behaviour cloning): MAGAISIL from sub-optimal demos, MAGAIL from
#   sub-optimal and from optimal demos;
# - what the additions do: MAGAISIL + BC assist (the earlier published configuration), MAGAISIL + BC warm start
#   only, filtered BC (BC on the trainer's pool, no PPO, no discriminator);
# - baselines: GASIL, BC, IPPO on the evaluation reward (from scratch);
# - the trainer-noise study of faithful MAGAISIL: B-Pref mistakes (epsilon 0.1, 0.25) and a stochastic trainer.
# The longest jobs come first, so the two workers stay busy to the end. Any launcher fits (hydra/launcher=slurm;
# hydra.launcher.n_jobs=N on a bigger machine); hydra.sweep.dir=... puts the sweep elsewhere.
defaults:
  - override /task: task1
  - override /hydra/launcher: parallel   # joblib, 2 jobs at once (conf/hydra/launcher/parallel.yaml)

# Budget (the paper reports no total): the targets are MAGAIL-optimal at 95 % of the optimal demos within
# 1000 episodes and MAGAISIL at 95 % of MAGAIL-optimal within 1500.
episodes: 1000
torch_threads: 1      # one core per job
progress: false       # parallel jobs' progress bars would overwrite each other; each job logs a summary
# The job's Hydra directory: every run of this sweep lives in the sweep dir, so two sweeps (another
# hydra.sweep.dir) never overwrite each other's checkpoints, and the report finds each run by its directory.
run_dir: ${hydra:runtime.output_dir}
# Ten seeds per row (Agarwal et al. 2021: interval estimates need >= 10 runs), trained together in one process.
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
mlflow:
  experiment: paper-task1

hydra:
  mode: MULTIRUN      # run_dir is the job's sweep directory, which only a multirun has
  sweep:
    dir: outputs/sweeps/paper
    subdir: ${task.name}/${label}   # one job per row; its seeds' runs are <job dir>/seed<k>
  sweeper:
    params:
      +combo: magaisil_suboptimal,magaisil_suboptimal_eps01,magaisil_suboptimal_eps025,magaisil_suboptimal_stochastic,magaisil_bc_assist_suboptimal,magaisil_bc_warmstart_suboptimal,magail_optimal,magail_suboptimal,gasil_suboptimal,ippo_suboptimal,filtered_bc_suboptimal,bc_suboptimal
