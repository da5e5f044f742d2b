# MAGAIL (Song et al. 2018) as in the paper's Methodology: IPPO actor-critics, each agent group rewarded
# by its own GAIL discriminator trained against the demonstrations. MAGAISIL with the pool switched off.
name: magail
reward: discriminator       # r_i = -log(1 - D_i(o, a)) (paper Eq. 5)
pool: false
pool_capacity: 2000         # paper Sec. Evaluation Metrics: 2000 state-action pairs
self_imitation: none
top_k: 10
bc_warmstart_steps: 2000    # not in the paper: behaviour-cloning steps on the demonstrations before RL
bc_on_swap_steps: 300       # not in the paper: behaviour-cloning steps on the new demonstrations after a swap
bc_lr: 0.001
bc_batch_size: 256
ppo:
  gamma: 0.99               # paper Sec. Evaluation Metrics
  lmbda: 1.0                # paper "lambda = 1.0", read as the GAE lambda
  clip_epsilon: 0.09        # paper: clipping factor 0.09
  entropy_coeff: 0.0        # the paper's weight of H(pi) is unreported; a bonus only added noise here
  critic_coeff: 0.5
  updates_per_episode: 9    # paper: generator updated 9 times per episode
  lr: 0.0001                # a small step keeps PPO from undoing the warm start
  max_grad_norm: 1.0
  normalize_advantage: true
  reward_scale: 1.0
discriminator:
  updates_per_episode: 3    # paper: discriminator updated 3 times per episode
  batch_size: 256           # paper: N = 256 pairs from the agent and N from the demonstrations
  lr: 0.0003
  hidden: [64, 64]
  gradient_penalty: 1.0     # not in the paper: regularises D so its reward stays informative
  spectral_norm: false
