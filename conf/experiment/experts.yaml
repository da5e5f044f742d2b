# @package _global_
# The paper's comparison with two sub-optimal experts:
#   python -m magaisil.train +experiment=experts && python -m magaisil.report outputs/sweeps/experts
# Rows: MAGAISIL and MAGAIL from the sub-optimal expert's demonstrations (conf/expert/suboptimal.yaml: 63 % of
# its recorded runs complete), the same from the safe sub-optimal expert's (conf/expert/suboptimal_safe.yaml:
# 97 % over 400 runs, the paper's symptoms smaller), and MAGAIL from optimal demonstrations, the reference of
# claim 2. The report judges claims 1-3 for each expert and shows the discriminator on demonstration pairs
# over training (its accuracy and output D on them), the evidence for the MAGAIL-sub row.
# Settings as conf/experiment/paper.yaml: Task I, 1000 episodes, each row ONE job of 10 seeds, two at a time.
defaults:
  - override /task: task1
  - override /hydra/launcher: parallel   # joblib, 2 jobs at once (conf/hydra/launcher/parallel.yaml)

episodes: 1000
torch_threads: 1      # one core per job
progress: false       # parallel jobs' progress bars would overwrite each other; each job logs a summary
run_dir: ${hydra:runtime.output_dir}   # a batch's seeds write <job dir>/seed<k>
# Ten seeds per row (Agarwal et al. 2021: interval estimates need >= 10 runs), trained together in one process.
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
mlflow:
  experiment: experts-task1

hydra:
  mode: MULTIRUN
  sweep:
    dir: outputs/sweeps/experts
    subdir: ${task.name}/${label}   # one job per row; its seeds' runs are <job dir>/seed<k>
  sweeper:
    params:
      +combo: magaisil_suboptimal_safe,magail_suboptimal_safe,magaisil_suboptimal,magail_suboptimal,magail_optimal
