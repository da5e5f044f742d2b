# A person at the terminal (magaisil.judges.console.ConsoleJudge) answers each agent's trajectory with the
# review page's keys (magaisil/judges/keys.py): a = accept, r = reject, s = skip, then Enter. The question
# is printed above the progress bar and stays on screen; unanswered offers count as no answer.
name: console
timeout_s: 30.0           # seconds to answer one offer before it counts as no answer (source "timeout")
max_pending: 16           # offers that may wait to be shown; training never blocks on the person
on_full: drop_oldest      # drop_oldest (oldest waiting offer: source "dropped") | wait (offer() blocks)
show_returns: false       # false: judge by eye, as the paper's trainer does (plot path, distances); true also
                          # prints the evaluation return vs the demonstrations' (the paper's test metric)
decision_log: null        # JSON-lines file recording every decision before training uses it; null = none
