# MAGAISIL (the paper): MAGAIL whose demonstrations are replaced by trajectories the trainer accepts. After
# each episode the trainer judges every agent's trajectory; accepted pairs fill a pool that, once full,
# replaces the group's demonstration store (paper Fig. 1). Faithful: no behaviour cloning.
defaults:
  - magaisil_schema
  - /algo_parts/ppo@_here_
  - /algo_parts/discriminator@_here_
  - /algo_parts/bc@_here_
  - _self_
name: magaisil
bc_on_swap_steps: 0         # not in the paper: BC steps on the new demonstrations after a swap
pool: true                  # false: the trainer still judges, but the store is never swapped (ablation)
pool_capacity: 2000         # paper Sec. Evaluation Metrics: 2000 state-action pairs
