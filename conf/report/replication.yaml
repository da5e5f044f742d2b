# The report's replication protocol (magaisil/report/replication.py; issue 24, point 2): every claim and
# contribution is judged on all seeds and on two disjoint halves of them; a verdict is decided only where both
# halves reach it too, else it is reported as fragile with both halves' numbers.
# how: halves   - the first and the second half of the sorted seeds (seeds 0-4 against 5-9; with three 10-seed
#                 jobs 0-29, seeds 0-14 against 15-29): the seeds a study ran first against fresh ones
#      parity   - even against odd seeds
#      held_out - held_out (seeds chosen before the run, never used for tuning) against the rest
how: halves
held_out: null
