# @package _global_
# A named departure from the paper (python -m magaisil.train +variant=learned_judge): a learned
# judge (magaisil/judges/learned.py) decides the offers it is sure about, so the trainer is asked fewer.
# Per agent group an ensemble of logistic models learns the trainer's accept / reject answers (skips,
# timeouts, drops are not labels) from per-episode summaries of what the person is shown (the wall distance,
# the gap to the leader, the heading deviation, the episode's length and its action changes:
# magaisil/judges/features.py); it never reads an evaluation reward. Its decisions are logged with source
# "learned" and its probability; a person's answers are never overridden. The paper's setting (no learned
# judge) stays the default: without this variant trainer.learned is absent and nothing changes.
# Measured by benchmarks/learned_judge.py --episodes 160 --repeats 5 (201 s on this 2-core machine under
# load): 276 offers of completed Task I episodes of the scripted experts, labelled by the rational simulated
# trainer (accept rates leader 0.66, follower 0.70); held-out, mean of 5 shuffles x 2 groups, threshold 0.9:
#   model                      answers    accuracy     decides      right where it decides
#   logistic x5 (this one)       20/50/100  .85/.87/.91  .45/.57/.62  .967/.970/.974
#   logistic x1                  20/50/100  .81/.84/.88  .52/.60/.64  .940/.969/.981
#   MLP x5 (16 tanh, Adam)       20/50/100  .84/.87/.90  .65/.72/.81  .947/.951/.950
#   logistic x5, wall+gap only   20/50/100  .83/.87/.87  .42/.54/.61  .976/.983/.987
# The MLP decides more but is wrong on 5 % of its own decisions at every size (a pool filled with one
# wrong trajectory in twenty); the single model is the least accurate at 20 answers, where the study's small
# budgets live; dropping the heading and action features costs 4 points of accuracy at 100 answers.
trainer:
  learned:
    enabled: true
    decide: true              # it decides the offers it is sure about (false: the "queries only" ablation)
    query: uncertainty        # the budget's questions go to the offers its members disagree on most (PEBBLE,
                              # Lee et al. 2021); selector: the desk's selector (the "pseudo-labels only" one)
    ensemble: 5               # members, online bagging (Poisson(1) weights): 5 is the top of the issue's
                              # 3-5 range, and its disagreement is what the questions are sent by; a refit
                              # of all 5 costs 10 ms median (benchmark), once per answer: nothing beside PPO
    threshold: 0.9            # mean P(accept) >= 0.9 accepts, <= 0.1 rejects, and every member on that side:
                              # its own decisions are right .97 of the time against a plain .85-.91 (above)
    min_labels: 20            # answers of a group before it decides any of that group's offers: the smallest
                              # benchmarked size, 20 of the 50 per group of a 100-answer budget
    min_each: 3               # ... of which at least 3 accepts and 3 rejects: a one-class model decides nothing
    window: 200               # it learns from the latest 200 answers: the bar rises as the pool swaps, so old
                              # answers (against weaker demonstrations) go stale; not measured (the benchmark's
                              # labels are against fixed demonstrations, so it keeps every answer)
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
