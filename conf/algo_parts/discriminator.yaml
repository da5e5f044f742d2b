# One GAIL discriminator D_g(o, a) per agent group (paper Sec. Methodology, Eq. 5). Included by the
# discriminator-rewarded algorithms (magail, magaisil, gasil).
discriminator:
  updates_per_episode: 3    # paper: discriminator updated 3 times per episode
  batch_size: 256           # paper: N = 256 pairs from the agent and N from the demonstrations
  lr: 0.001                 # unreported; 1e-3 vs 3e-4 measured: MAGAIL-opt reaches 95 % of the optimal level
                            # within 1000 episodes only with 1e-3 (32 envs); see README
  hidden: [64, 64]
  gradient_penalty: 0.0     # not in the paper: 0 (the bc_assist variant keeps the earlier 1.0)
  spectral_norm: false
