# python -m magaisil.train task=task1 algo=magaisil demos=suboptimal seed=0
defaults:
  - train_schema
  - task: task1
  - env: default
  - algo: magaisil
  - demos: suboptimal
  - trainer: simulated
  - _self_

seed: 0
episodes: 1000        # budget: finished training episodes in all
num_envs: 32          # parallel environments (B)
rollout_steps: 64     # env steps per environment per collector batch
device: cpu           # cpu | cuda | cuda:N
torch_threads: 1      # the networks are tiny: a second thread only adds contention (16x slower measured)
checkpoint_every: 10  # collector batches between checkpoints (also at the end)
plot_every: 100       # finished episodes between trajectory plots saved as artifacts
resume: null          # a run directory to continue (same MLflow run)
overwrite: false      # true: replace the run already in run_dir (default: refuse, naming what is there)
verbose: false        # true: torchrl's and MLflow's INFO lines on the console too
# A row of a comparison (the report groups runs by it); experiment rows (conf/combo/) set their own.
label: ${algo.name}-${demos.name}
run_dir: outputs/runs/${task.name}/${label}/seed${seed}
progress: true
stop_after_batches: null  # stop early after N batches (tests simulate a crash with it)
model:
  hidden: [64, 64]    # actor and critic MultiAgentMLP cells
  share_followers: true
mlflow:
  tracking_uri: sqlite:///outputs/mlflow.db
  experiment: null    # default: the task name
  run_name: null      # default: <label>-seed<seed>

hydra:
  callbacks:            # refuse a run_dir or sweep dir that holds earlier work before Hydra writes into it
    refuse_existing:
      _target_: magaisil.rundir.RefuseExistingRuns
  run:
    dir: ${run_dir}
  sweep:
    dir: outputs/sweeps/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${task.name}/${label}/seed${seed}
  job:
    chdir: false
