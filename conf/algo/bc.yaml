# Behaviour cloning: supervised cross-entropy on the demonstrations; rollouts only measure it.
defaults:
  - bc_schema
  - /algo_parts/bc@_here_
  - _self_
name: bc
updates_per_episode: 9      # BC minibatch steps per episode's worth of rollouts: as many as PPO takes
