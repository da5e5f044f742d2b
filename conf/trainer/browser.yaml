# A person judges each episode's agents on a local web page (magaisil.judges.browser.BrowserJudge) while
# training continues. Training prints the page's address with its access token; on a remote machine open
# it through an SSH tunnel: ssh -N -L <port>:127.0.0.1:<port> <host>.
name: browser
host: 127.0.0.1           # address to listen on; anything but loopback also needs allow_remote: true
port: 0                   # 0 = any free port (printed); set one to keep the same address across runs
token: null               # access token in the address; null = a fresh random one; else >= 16 of [A-Za-z0-9_-]
allow_remote: false       # true: allow a non-loopback host (logs a warning: plain HTTP, anyone with the token)
max_pending: 16           # offers that may wait behind the episode on screen
on_full: drop_oldest      # drop_oldest (oldest waiting episode: source "dropped") | wait (training pauses)
timeout_s: null           # seconds before the episode on screen counts as no answer ("timeout"); null = never
show_returns: false       # false: the page shows what the paper's trainer judges by eye (trajectories in the
                          # pipe, time series against the current demonstrations, pool, decisions); true also
                          # shows evaluation returns, their difference to the demonstrations' and the learning
                          # curve (the paper's test metric, which the method exists to do without)
offers_dir: null          # only plots in this directory are served; null = "offers" beside the decision log
decision_log: null        # JSON-lines record of every decision, written before it is used (set by training)
