# @package _global_
# How many answers the method needs: faithful MAGAISIL from sub-optimal demos on Task I with the
# simulated trainer, at query budgets of 50, 150 and 500 offers per run and unlimited (every successful episode,
# the paper's setting), selectors random and discriminator, plus the B-Pref mistake and stochastic models at 150:
#   python -m magaisil.train +experiment=workload && python -m magaisil.report outputs/sweeps/workload_d1f303a
# The report's workload section plots final return and episodes to 95 % of the optimal level against answers
# asked, and says how many answers claim 1 needs, which selector needs fewer and what a person's time that is
# (conf/report/workload.yaml). 9 rows, each ONE job training its 10 seeds as a seed batch, two jobs
# at a time, as conf/experiment/paper.yaml.
# A person-judged session joins the main study's sweep dir, outputs/sweeps/workload (workload_learned.yaml), as its own
# row: +combo=magaisil_suboptimal_person (docs/judging.md).
defaults:
  - override /task: task1
  - override /hydra/launcher: parallel   # joblib, 2 jobs at once (conf/hydra/launcher/parallel.yaml)

episodes: 1000        # as the paper sweep (conf/experiment/paper.yaml): its faithful row is this study's "unlimited"
torch_threads: 1      # one core per job
progress: false       # parallel jobs' progress bars would overwrite each other
run_dir: ${hydra:runtime.output_dir}   # a batch's seeds write <job dir>/seed<k>
# Ten seeds per row (Agarwal et al. 2021: interval estimates need >= 10 runs), trained together in one process.
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
mlflow:
  experiment: workload-task1

hydra:
  mode: MULTIRUN
  sweep:
    dir: outputs/sweeps/workload_d1f303a   # its own: workload_learned.yaml's 17 rows share three of these jobs
    subdir: ${task.name}/${label}   # one job per row
  sweeper:
    params:
      +combo: magaisil_suboptimal,magaisil_suboptimal_budget500_random,magaisil_suboptimal_budget500_discriminator,magaisil_suboptimal_budget150_random,magaisil_suboptimal_budget150_discriminator,magaisil_suboptimal_budget150_discriminator_eps01,magaisil_suboptimal_budget150_discriminator_stochastic,magaisil_suboptimal_budget50_random,magaisil_suboptimal_budget50_discriminator
