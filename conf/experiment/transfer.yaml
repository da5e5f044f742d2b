# @package _global_
# Sim-to-sim transfer: MAGAISIL from sub-optimal and MAGAIL from optimal demonstrations, trained on
# each vehicle model (Nomoto, the default; REMUS 100 manoeuvring, env=manoeuvring, from its own
# demonstrations), each final policy then tested greedily on both models, Tasks I-III:
#   python -m magaisil.train +experiment=transfer
#   python -m magaisil.train +experiment=transfer env=manoeuvring demos.dynamics=nomoto \
#       hydra.sweep.dir=outputs/sweeps/transfer_cross     # optional row: manoeuvring-trained from Nomoto's demos
#   python -m magaisil.report.transfer outputs/sweeps/transfer [outputs/sweeps/transfer_cross] \
#       --out docs/results/transfer
# Seeds: 10 per row, each row ONE job training its seeds as a seed batch, two jobs at a time.
# The jobs' own settings are the paper's (conf/experiment/paper.yaml), 1000 episodes on Task I.
defaults:
  - override /task: task1
  - override /hydra/launcher: parallel   # joblib, 2 jobs at once (conf/hydra/launcher/parallel.yaml)

episodes: 1000
torch_threads: 1
progress: false
run_dir: ${hydra:runtime.output_dir}
# Rows: <algo>-<demos>-<the model trained on>; the sweep's subdirectories are named by it.
label: ${algo.name}-${demos.name}-${env.dynamics.model}
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]   # Agarwal et al. 2021: interval estimates need >= 10 runs
mlflow:
  experiment: transfer-task1

hydra:
  mode: MULTIRUN
  sweep:
    dir: outputs/sweeps/transfer
    subdir: ${label}   # one job per row; its seeds' runs are <job dir>/seed<k>
  sweeper:
    params:
      env: default,manoeuvring
      +combo: magaisil_suboptimal,magail_optimal
