# MAGAIL (Song et al. 2018) as in the paper's Methodology: IPPO actor-critics, each agent group rewarded by
# its own GAIL discriminator trained against the demonstrations, r = -log(1 - D(o, a)) (Eq. 5). Faithful: no
# behaviour cloning (conf/variant/bc_assist.yaml is the assisted departure).
defaults:
  - magail_schema
  - /algo_parts/ppo@_here_
  - /algo_parts/discriminator@_here_
  - /algo_parts/bc@_here_
  - _self_
name: magail
bc_on_swap_steps: 0         # not in the paper: BC steps on the new demonstrations after a swap / refresh
