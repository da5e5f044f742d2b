# Demonstrations of the safe sub-optimal scripted expert (conf/expert/suboptimal_safe.yaml).
name: suboptimal_safe
path: null    # default: datasets/<task>_suboptimal_safe.pt (another env.dynamics.model: ..._<model>.pt)
# Demonstrations of which dynamics: null = the env's (demonstrations of another model are refused);
# naming another model (nomoto | manoeuvring) loads its demonstrations on purpose: a transfer study.
dynamics: null
