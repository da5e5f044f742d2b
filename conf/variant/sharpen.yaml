# @package _global_
# Departure (python -m magaisil.train +variant=sharpen; docs/greedy.md, docs/departures.md): the paper's
# settings plus a final low-temperature phase. The entropy coefficient stays at the paper row's 0.01 for the
# first half of each seed's budget, then falls linearly to an entropy penalty of -0.02 at its end, so that the
# policy the greedy test runs (the argmax) is close to the one PPO trained on (its samples).
algo:
  ppo:
    entropy_coeff_final: -0.02
    entropy_anneal_from: 0.5
label: ${algo.name}_sharpen-${demos.name}
