# @package _global_
# A named departure from the paper (python -m magaisil.train +variant=learned_judge; issue 26): a learned
# judge (magaisil/judges/learned.py) decides the offers it is sure about, so the trainer is asked fewer.
# Per agent group an ensemble of logistic models learns the trainer's accept / reject answers (skips,
# timeouts, drops are not labels) from per-episode summaries of what the person is shown (the wall distance,
# the gap to the leader, the heading deviation, the episode's length and its action changes:
# magaisil/judges/features.py); it never reads an evaluation reward. Its decisions are logged with source
# "learned" and its probability; a person's answers are never overridden. The paper's setting (no learned
# judge) stays the default: without this variant trainer.learned is absent and nothing changes.
# The numbers below are measured by benchmarks/learned_judge.py (Task I scripted-expert offers labelled by
# the rational simulated trainer; held-out accuracy after 20 / 50 / 100 answers per group).
trainer:
  learned:
    enabled: true
    decide: true              # it decides the offers it is sure about (false: the "queries only" ablation)
    query: uncertainty        # the budget's questions go to the offers its members disagree on most (PEBBLE,
                              # Lee et al. 2021); selector: the desk's selector (the "pseudo-labels only" one)
    ensemble: 5               # members, online bagging (Poisson(1) weights): 5 is the top of the issue's
                              # 3-5 range, and its disagreement is what the questions are sent by; a refit
                              # of all 5 costs about a millisecond (benchmark), nothing beside a PPO batch
    threshold: 0.9            # mean P(accept) >= 0.9 accepts, <= 0.1 rejects, and every member on that side:
                              # on the benchmark its own decisions are more accurate than its plain accuracy
    min_labels: 20            # answers of a group before it decides any of that group's offers: the smallest
                              # benchmarked size, a fifth of a 100-answer budget split over two groups
    min_each: 3               # ... of which at least 3 accepts and 3 rejects: a one-class model decides nothing
    window: 200               # it learns from the latest 200 answers: the bar rises as the pool swaps, so old
                              # answers (against weaker demonstrations) go stale
    l2: 1.0                   # ridge on the standardised weights: 13 features from 20 answers need it
    audit_fraction: 0.1       # a tenth of its decisions is audited: with the simulated trainer compared at
                              # once, outside the budget; with a person asked (within the budget), the
                              # person's answer applied
    min_audits: 10            # audits before its agreement may stop it (fewer say too little)
    audit_window: 30          # the stopping rule reads the latest 30 audits, not the whole run: the bar rises
                              # as the pool swaps, and a hundred early agreements would hide a late drift;
                              # at a true agreement of 90%, 22 or fewer of 30 happens 0.8% of the time (85%: 7%)
    min_agreement: 0.75       # below 75% agreement with the trainer it stops deciding for the rest of the
                              # run, and says so in one line; every offer then goes back to the trainer
label: ${algo.name}_learned_judge-${demos.name}
