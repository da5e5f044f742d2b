# MAGAISIL (the paper): MAGAIL whose demonstrations are replaced by trajectories the trainer accepts.
defaults:
  - magail
  - _self_
name: magaisil
pool: true
self_imitation: judge
