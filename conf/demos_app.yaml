# python -m magaisil.demos task=task1 expert=suboptimal episodes=10  (config of the demonstration recorder)
defaults:
  - demos_schema
  - task: task1
  - env: default
  - expert: suboptimal
  - _self_

episodes: 20          # completed demonstration episodes to keep
num_envs: 20          # episodes recorded in parallel
seed: 0
device: cpu
# A user's recordings go under outputs/ (never into the tracked datasets/, whose six shipped stores only
# `make demos` re-records, passing out=datasets/...); the name says the task, expert, vehicle model and
# formation (task1_suboptimal, task1_suboptimal_manoeuvring, task1_suboptimal-2followers), and training
# finds a run's there, before the shipped one of that name (magaisil/demos.py: locate_store).
out: outputs/datasets/${magaisil.dataset_name:${task.name},${expert.name},${env.dynamics.model},${env.num_followers}}.pt
plots: 3              # episodes drawn into <out>_plots/ (0: none)
overwrite: false      # true: replace an existing store (the shipped datasets/ included); default: refuse

hydra:
  callbacks:            # config errors (episodes=0, unknown keys, device) before Hydra creates anything
    check:
      _target_: magaisil.callbacks.CheckBeforeRun
  run:                  # Hydra's own log of one recording (the store, episodes and plots sit beside `out`)
    dir: outputs/demos/${task.name}_${expert.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/demos
    subdir: ${task.name}_${expert.name}
  job:
    chdir: false
