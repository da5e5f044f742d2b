# Simulated trainer (magaisil.judges.simulated.SimulatedJudge): accepts an agent's trajectory when the
# episode succeeded and its evaluation return beats the demonstrations'. Noise models after B-Pref
# (Lee et al. 2021, "B-Pref: Benchmarking Preference-Based Reinforcement Learning"); defaults = rational.
name: simulated
beta: null            # B-Pref stochastic: P(accept) = exp(bR)/(exp(bR)+exp(bR_demo)), b=beta; null: off
gamma: 1.0            # B-Pref myopic: step t of T weighs gamma^(T-1-t); 1.0 = every step counts fully
epsilon: 0.0          # B-Pref mistake: probability of flipping the answer
skip_threshold: null  # B-Pref skip: no answer when both returns are below this; null = never skip
seed: 0               # seed of the judge's own numpy generator (its state is checkpointed)
decision_log: null    # JSON-lines file recording every decision before training uses it; null = none
# What is asked at all (the offer desk, magaisil/judges/asking.py). The defaults keep the paper's
# setting: every successful episode's agents are judged. A failed episode (collision, wall, lost formation,
# time limit) is rejected without being shown, for every trainer, as the simulated trainer answers it anyway.
offer_failed: false       # true: show failed episodes too (each still rejected by the simulated trainer)
budget: null              # offers asked per run (or per budget_every episodes); null = every one
budget_every: null        # null: the budget is spread over the run's episodes; N: budget offers per N episodes
selector: all             # all (first come) | random | discriminator (the group's own D finds it most
                          # expert-like); picks from the episodes that arrived since the last question
