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
seed: 0             # the perturbed starts and the sampled actions
# Beside the paper's test (the top-level numbers of metrics.json: the single fixed start), the policy from
# `starts` seeded starts, each AUV's position moved across the centerline and its heading turned by its own
# uniform offset within the range below (env.start, docs/world.md), run greedy and sampled from the same
# starts; metrics.json's `perturbed` records the starts. starts: 0 runs the paper's test alone.
# The range: benchmarks/start_range.py (100 seeded starts per cell, seed 0, at 23cc4be + this change): the
# optimal expert succeeds in 98-100 % of the starts in every cell of lateral 0-9 m x heading 0-30 deg on
# Tasks I-III (98 % at 6 m / 20 deg on Tasks I and II, 100 % on Task III); the sub-optimal one in 76-82 % on
# Tasks I and II (82 % from the fixed start, first episodes, no filter) and 99-100 % on Task III, so the
# offsets cost the experts nothing measurable. The range is the largest cell of that grid within the spread
# the shipped sub-optimal demonstrations of Task I visit on the straights (95th percentile 6.0 m off the
# centerline, 28.2 deg off its heading): a start the policy was shown, not one only a privileged controller
# recovers from.
perturbed:
  starts: 20
  lateral: 6.0      # m
  heading_deg: 20.0 # deg

hydra:
  callbacks:            # config errors before Hydra creates anything
    check:
      _target_: magaisil.callbacks.CheckBeforeRun
  run:
    dir: outputs/eval
  output_subdir: null
  job:
    chdir: false
