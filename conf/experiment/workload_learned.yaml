# @package _global_
# How many answers the method needs, with and without a learned judge: faithful MAGAISIL from
# sub-optimal demos on Task I with the simulated trainer, 1000 episodes, 10 seeds per row, the whole study in
# one sweep (it made docs/results/workload/):
#   python -m magaisil.train +experiment=workload_learned && python -m magaisil.report outputs/sweeps/workload
# Rows (17, each ONE job training its 10 seeds as a seed batch, two jobs at a time, in this order so that
# a sweep cut short has the rows the targets need first):
#   - unlimited (the paper's setting: every successful episode is offered; the paper sweep's faithful row);
#   - budgets 300, 100, 50, 150 and 25 with the learned judge (conf/variant/learned_judge.yaml, discriminator
#     selector until its models are ready) and each without it; 300 is the issue's second target (within the
#     unlimited row's intervals), 100 its first (claim 1);
#   - ablations at 100: pseudo-labels only (it decides, the questions stay the selector's) and uncertainty
#     queries only (it decides nothing, the questions go where its ensemble disagrees);
#   - trainer noise at 100 answers, with and without it: B-Pref mistake epsilon 0.1, stochastic beta 0.1.
# conf/experiment/workload.yaml (the earlier study: the random selector, 500 answers, noise at 150) has three
# of these rows (unlimited, 50 and 150 without the learned judge) and so its own sweep dir, where its jobs
# cannot collide with these. Rows with the learned judge log judge/learned_*
# (decisions, agreement with the trainer on the audited tenth, precision of its accepts).
defaults:
  - override /task: task1
  - override /hydra/launcher: parallel   # joblib, 2 jobs at once (conf/hydra/launcher/parallel.yaml)

episodes: 1000        # as conf/experiment/workload.yaml
torch_threads: 1      # one core per job
progress: false       # parallel jobs' progress bars would overwrite each other
run_dir: ${hydra:runtime.output_dir}   # a batch's seeds write <job dir>/seed<k>
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]  # ten per row (Agarwal et al. 2021), trained together in one process
mlflow:
  experiment: workload-task1

hydra:
  mode: MULTIRUN
  sweep:
    dir: outputs/sweeps/workload
    subdir: ${task.name}/${label}   # one job per row
  sweeper:
    params:
      +combo: magaisil_suboptimal,magaisil_suboptimal_budget300_discriminator_learned,magaisil_suboptimal_budget300_discriminator_nolearned,magaisil_suboptimal_budget100_discriminator_learned,magaisil_suboptimal_budget100_discriminator_nolearned,magaisil_suboptimal_budget50_discriminator_learned,magaisil_suboptimal_budget50_discriminator,magaisil_suboptimal_budget150_discriminator_learned,magaisil_suboptimal_budget150_discriminator,magaisil_suboptimal_budget25_discriminator_learned,magaisil_suboptimal_budget25_discriminator_nolearned,magaisil_suboptimal_budget100_discriminator_learned_pseudolabels,magaisil_suboptimal_budget100_discriminator_learned_queries,magaisil_suboptimal_budget100_discriminator_eps01_learned,magaisil_suboptimal_budget100_discriminator_eps01_nolearned,magaisil_suboptimal_budget100_discriminator_stochastic_learned,magaisil_suboptimal_budget100_discriminator_stochastic_nolearned
