# The IPPO actor-critic update every RL algorithm shares (paper Sec. Methodology / Evaluation Metrics).
# Included by conf/algo/*.yaml; not an algorithm of its own. The paper's stated values are kept; the ones it
# leaves open were chosen by measurement (README "Tuning the faithful method").
ppo:
  gamma: 0.99               # paper Sec. Evaluation Metrics
  lmbda: 1.0                # paper "lambda = 1.0", read as the GAE lambda
  clip_epsilon: 0.09        # paper: clipping factor 0.09
  updates_per_episode: 9    # paper: generator updated 9 times per episode
  entropy_coeff: 0.01       # unreported; 0.01 vs 0 measured: 1000-ep MAGAIL-opt leader 154 vs 145 (lr 1e-3)
  entropy_coeff_final: null # not in the paper (null: constant): the coefficient at the end of the budget,
  entropy_anneal_from: 0.0  # reached linearly from this fraction of it on (docs/greedy.md, variant sharpen)
  lr: 0.001                 # unreported; 1e-3 vs 3e-4 / 3e-3 measured: fastest to the optimal level, 3e-3 unstable
  critic_coeff: 0.5
  max_grad_norm: 1.0
  normalize_advantage: true
  reward_scale: 1.0
