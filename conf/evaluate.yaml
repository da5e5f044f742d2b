# python -m magaisil.evaluate checkpoint=<run dir or checkpoint.pt> task=task2
defaults:
  - evaluate_schema
  - task: task1
  - _self_

checkpoint: ???
env: null           # null: the training run's env config
episodes: 3         # episodes run in parallel (identical when greedy and without disturbances)
greedy: true        # most likely action instead of sampling
reference: auto     # auto: the task's sub-optimal demos of the model evaluated on; optimal | suboptimal | none | a path
out_dir: null       # default: <run dir>/eval/<task>
overwrite: false    # true: replace an evaluation already in out_dir (default: refuse)
device: cpu
seed: 0

hydra:
  callbacks:            # config errors before Hydra creates anything
    check:
      _target_: magaisil.callbacks.CheckBeforeRun
  run:
    dir: outputs/eval
  output_subdir: null
  job:
    chdir: false
