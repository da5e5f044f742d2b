# Demonstrations of the optimal scripted expert (conf/expert/optimal.yaml).
name: optimal
path: null    # default: datasets/<task>_optimal.pt
