# GASIL (Guo et al. 2018), multi-agent: the discriminator imitates the agent's own top-K episodes by the
# pre-defined evaluation return (seeded with the demonstrations) - the comparison the paper argues against.
defaults:
  - gasil_schema
  - /algo_parts/ppo@_here_
  - /algo_parts/discriminator@_here_
  - /algo_parts/bc@_here_
  - _self_
name: gasil
bc_on_swap_steps: 0         # BC steps on the top-K buffer after each refresh (0: as GASIL states it)
top_k: 10                   # episodes kept per agent group
