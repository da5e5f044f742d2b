# @package _global_
# A named departure from the paper (python -m magaisil.train +variant=bc_assist): behaviour cloning assists
# the GAIL learner. 2000 BC steps on the demonstrations before RL, 300 on the new demonstrations after each
# swap of the pool (or top-K refresh), and the PPO / discriminator settings that protect the warm start.
# This is the configuration behind the project's first published results; the report measures what it adds.
algo:
  bc_warmstart_steps: 2000
  bc_on_swap_steps: 300
  ppo:
    lr: 0.0001              # a small step keeps PPO from undoing the warm start
    entropy_coeff: 0.0      # a bonus made the policies drift from the warm start
  discriminator:
    lr: 0.0003
    gradient_penalty: 1.0   # regularises D so its reward stays informative next to the cloned policy
num_envs: 32              # (the earlier defaults, kept so this variant is the published configuration)
rollout_steps: 64
checkpoint_every: 10      # the earlier defaults: 32 x 64 frames a batch, a checkpoint (and env reset) every 10
label: ${algo.name}_bc_assist-${demos.name}
