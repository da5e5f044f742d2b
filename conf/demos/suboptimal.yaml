# Demonstrations of the sub-optimal scripted expert (conf/expert/suboptimal.yaml).
name: suboptimal
path: null    # default: datasets/<task>_suboptimal.pt
