# Behaviour cloning: supervised cross-entropy on the demonstrations; rollouts only measure it.
defaults:
  - magail
  - _self_
name: bc
reward: none
