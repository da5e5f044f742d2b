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
