# A person at the terminal (magaisil.judges.console.ConsoleJudge) answers y/n/s for each agent's
# trajectory while training continues; unanswered offers count as no answer.
name: console
timeout_s: 30.0           # seconds to answer one offer before it counts as no answer (source "timeout")
max_pending: 16           # offers that may wait to be shown; training never blocks on the person
on_full: drop_oldest      # drop_oldest (oldest waiting offer: source "dropped") | wait (offer() blocks)
decision_log: null        # JSON-lines file recording every decision before training uses it; null = none
