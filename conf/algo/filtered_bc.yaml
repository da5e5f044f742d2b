# Filtered BC: behaviour cloning whose demonstration store is swapped by the trainer's pool, exactly as in
# MAGAISIL, but with no PPO and no discriminator. A baseline for what the trainer's filter does alone.
defaults:
  - filtered_bc_schema
  - /algo_parts/bc@_here_
  - _self_
name: filtered_bc
updates_per_episode: 9      # BC minibatch steps per episode's worth of rollouts, on the current store
bc_on_swap_steps: 0         # extra BC steps right after a swap (0: the per-batch steps follow the new store)
pool: true
pool_capacity: 2000         # paper Sec. Evaluation Metrics: 2000 state-action pairs, as MAGAISIL
