# GASIL (Guo et al. 2018), multi-agent: the discriminator imitates the agent's own top-K episodes by the
# pre-defined evaluation return (seeded with the demonstrations) - the comparison the paper argues against.
defaults:
  - magail
  - _self_
name: gasil
self_imitation: top_k
top_k: 10                   # episodes kept per agent group
