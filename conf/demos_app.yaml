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
out: null             # default: datasets/<task>_<expert>.pt in the repository
plots: 3              # episodes drawn into outputs/demos/.../ (0: none)
overwrite: false      # true: replace an existing store (the shipped datasets/ included); default: refuse

hydra:
  run:
    dir: outputs/demos/${task.name}_${expert.name}
  sweep:
    dir: outputs/demos
    subdir: ${task.name}_${expert.name}
  job:
    chdir: false
