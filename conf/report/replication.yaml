# The report's replication protocol (magaisil/report/replication.py): every claim and
# contribution is judged on all seeds and on two disjoint halves of them; a verdict is decided only where both
# halves reach it too, else it is reported as fragile with both halves' numbers.
# how: halves   - the first and the second half of the sorted seeds (seeds 0-4 against 5-9; with three 10-seed
#                 jobs 0-29, seeds 0-14 against 15-29): the seeds a study ran first against fresh ones
#      parity   - even against odd seeds
#      held_out - held_out (seeds chosen before the run, never used for tuning) against the rest
# held_out with halves or parity: seeds kept out of the main sample, named here before
#   anything runs and trained by the paper-claims preset (conf/experiment/paper_claims.yaml, seeds 30-39);
#   each claim is judged on the main seeds, on their two halves and on the held-out seeds apart, and the
#   report says where the held-out verdict differs. A sweep that ran none of them (e.g. seeds 0-9) is judged
#   on all its seeds as before.
# tuning_seeds: the seeds the settings were tuned on (seed 0, make train's): never held out, they stay in the
#   main sample.
how: halves
held_out: [30, 31, 32, 33, 34, 35, 36, 37, 38, 39]
tuning_seeds: [0]
