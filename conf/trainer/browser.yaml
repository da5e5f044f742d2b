# A person judges each episode's agents on a local web page (magaisil.judges.browser.BrowserJudge) while
# training continues. Training prints the page's address with its access token; on a remote machine open
# it through an SSH tunnel: ssh -N -L <port>:127.0.0.1:<port> <host>.
name: browser
host: 127.0.0.1           # address to listen on; anything but loopback also needs allow_remote: true
port: 0                   # 0 = any free port (printed); set one to keep the same address across runs
token: null               # access token in the address; null = a fresh random one; else >= 16 of [A-Za-z0-9_-]
allow_remote: false       # true: allow a non-loopback host (logs a warning: plain HTTP, anyone with the token)
max_pending: 16           # offers that may wait behind the episode on screen
on_full: pace             # pace (training waits while you answer, drops once away_s passes without an answer)
                          # | drop_oldest (oldest waiting episode: source "dropped") | wait (training waits)
away_s: 60.0              # seconds without an answer after which on_full=pace counts the person as away
timeout_s: null           # seconds before the episode on screen counts as no answer ("timeout"); null = never
show_returns: false       # false: the page shows what the paper's trainer judges by eye (trajectories in the
                          # pipe, time series against the current demonstrations, pool, decisions); true also
                          # shows evaluation returns, their difference to the demonstrations' and the learning
                          # curve (the paper's test metric, which the method exists to do without)
show_at_once: 4            # episodes on screen side by side, each agent one key press (a / r / s, the selection
                          # then moves on); 4 fit a laptop screen at the plot's width. None of them is dropped
offers_dir: null          # only plots in this directory are served; null = "offers" beside the decision log
decision_log: null        # JSON-lines record of every decision, written before it is used (set by training)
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
