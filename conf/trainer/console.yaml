# A person at the terminal (magaisil.judges.console.ConsoleJudge) answers each agent's trajectory with the
# review page's keys (magaisil/judges/keys.py): a = accept, r = reject, s = skip, then Enter. The question
# is printed above the progress bar and stays on screen; unanswered offers count as no answer.
name: console
timeout_s: 30.0           # seconds to answer one offer before it counts as no answer (source "timeout")
max_pending: 16           # offers that may wait to be shown behind the one on screen
on_full: pace             # pace (training waits while you answer, drops once away_s passes without an answer)
                          # | drop_oldest (oldest waiting offer: source "dropped") | wait (offer() blocks)
away_s: 60.0              # seconds without an answer after which on_full=pace counts the person as away
show_returns: false       # false: judge by eye, as the paper's trainer does (plot path, distances); true also
                          # prints the evaluation return vs the demonstrations' (the paper's test metric)
decision_log: null        # JSON-lines file recording every decision before training uses it; null = none
# on_full: pace is the default for a person (docs/judging.md, "Pacing"; benchmarks/console_pacing.py): with
# drop_oldest a person answering every 4 s lost more offers than they answered, as training outran them.
# Training waits while the queue is full and the person's latest answer is under away_s old, and drops the
# oldest waiting offer once they have stepped away, so a run on a shared machine is stalled by away_s at most;
# every drop is counted on the progress bar (drop=), on the console and on the page. on_full=wait always
# waits, so every question is asked: the setting for a session that must answer all of them (README, "A
# judging session"), and the paper's trainer judging every episode.
# What is asked at all (the offer desk, magaisil/judges/asking.py). The defaults keep the paper's
# setting: every successful episode's agents are judged. A failed episode (collision, wall, lost formation,
# time limit) is rejected without being shown, for every trainer, as the simulated trainer answers it anyway.
offer_failed: false       # true: show failed episodes too (each still rejected by the simulated trainer)
budget: null              # offers asked per run (or per budget_every episodes); null = every one
budget_every: null        # null: the budget is spread over the run's episodes; N: budget offers per N episodes
selector: all             # all (first come) | random | discriminator (the group's own D finds it most
                          # expert-like); picks from the episodes that arrived since the last question
