# @package _global_
# Ablation (python -m magaisil.train +variant=bc_warmstart): the faithful settings plus only the BC warm
# start of bc_assist (2000 steps on the demonstrations before RL), to measure the warm start on its own.
algo:
  bc_warmstart_steps: 2000
label: ${algo.name}_bc_warmstart-${demos.name}
