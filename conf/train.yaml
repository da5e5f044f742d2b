# python -m magaisil.train task=task1 algo=magaisil demos=suboptimal seed=0
defaults:
  - train_schema
  - task: task1
  - env: default
  - algo: magaisil
  - demos: suboptimal
  - trainer: simulated
  - _self_

# The seeds a job trains: `seeds=[0,1,2]` is a batch in one process (magaisil.seeding), `seed=3` sugar for
# `seeds=[3]` (magaisil.rundir.batch_seeds, the one place that reads both). seed follows the batch's first
# seed; a seed that disagrees with seeds is refused (magaisil.config.validate_train), never ignored.
seeds: null
seed: ${oc.select:seeds.0,0}
# A batch's seed k is bitwise the run seed=k makes alone (same machine and commit): networks, GAE and PPO
# minibatches per seed (magaisil.seeding). false: one vmapped call for all seeds, minibatches padded to the
# widest; faster, but its seeds are NOT solo-reproducible (MLflow records the param seed_batch_exact).
seed_batch_exact: true
episodes: 1000        # budget: finished training episodes in all
# Parallel environments (B) and env steps per environment per collector batch: the policy is updated after
# every B x rollout_steps frames (the paper leaves this open; it updates after each episode). Measured on
# faithful MAGAIL from optimal demos, seed 0: 8 x 32 reaches 95 % of the optimal demos' return after ~400
# episodes; 32 x 64 (the earlier default) after ~1000, because early crash episodes are short and a 2048-frame
# batch then holds ~100 of them, so the policy changed only ~10 times in the first few hundred episodes.
num_envs: 8
rollout_steps: 32
device: cpu           # cpu | cuda | cuda:N
torch_threads: 1      # the networks are tiny: a second thread only adds contention (16x slower measured)
# Collector batches between checkpoints (also at the end). Each checkpoint resets the environments (so a
# resume is exact); an episode cut there is trained on but not counted, so keep it long against episodes:
# 100 x 256 frames = 3,200 steps per environment, ~15 full Task I episodes.
checkpoint_every: 100
plot_every: 100       # finished episodes between trajectory plots saved as artifacts
# Their resolution: 1200 px wide at 100 dpi. They are drawn for every seed of a batch (10 seeds x 10 plots a
# 1000-episode run); at 150 dpi (the offers a person judges, and the reports) a panel took 10-45 % longer in
# repeated runs of benchmarks/panel_speed.py (this machine's timings are noisy).
plot_dpi: 100
resume: null          # a run directory to continue (same MLflow run)
overwrite: false      # true: replace the run already in run_dir (default: refuse, naming what is there)
verbose: false        # true: torchrl's and MLflow's INFO lines on the console too
# A row of a comparison (the report groups runs by it); experiment rows (conf/combo/) set their own.
# <algo>-<demos>, plus a part for each non-default vehicle model, demonstrations' model and follower count
# (magaisil.rundir.run_label): magaisil-suboptimal, magaisil-suboptimal-manoeuvring, ...-2followers.
label: ${magaisil.run_label:${algo.name}-${demos.name},${env.dynamics.model},${env.num_followers},${demos.dynamics}}
# The run dir adds those parts to a label that lacks them (a variant's, a combo's or label=...), so that
# runs that differ in them never share a directory. A solo run's last part is seed<k>; a seed batch's runs
# are in the batch's own directory, seeds0-9/seed<k> (magaisil.rundir.seed_dir): resume= takes that directory.
run_dir: outputs/runs/${task.name}/${magaisil.run_label:${label},${env.dynamics.model},${env.num_followers},${demos.dynamics}}/${magaisil.seed_dir:${seeds},${seed}}
progress: true
stop_after_batches: null  # stop early after N batches (tests simulate a crash with it)
model:
  hidden: [64, 64]    # actor and critic MultiAgentMLP cells
  share_followers: true
mlflow:
  tracking_uri: sqlite:///outputs/mlflow.db
  experiment: null    # default: the task name
  run_name: null      # default: the run dir below outputs/ (runs/main, sweeps/<sweep>/<task>/<label>/seed<k>)

hydra:
  callbacks:            # refuse a run_dir or sweep dir that holds earlier work before Hydra writes into it
    refuse_existing:
      _target_: magaisil.callbacks.RefuseExistingRuns
  run:                  # a resume runs in the run it resumes (and writes nothing anywhere else)
    dir: ${magaisil.first_set:${resume},${run_dir}}
  output_subdir: ${magaisil.hydra_subdir:${resume}}  # .hydra; a resume's beside it, .hydra/resume-<time>
  sweep:
    dir: outputs/sweeps/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${task.name}/${magaisil.run_label:${label},${env.dynamics.model},${env.num_followers},${demos.dynamics}}/seed${seed}
  job:
    chdir: false
