"""The console trainer: its keys (the review page's), what it shows, and a person at a real terminal.

The last test runs ``python -m magaisil.train trainer=console`` in a pseudo-terminal with the progress bar
on, replays what the terminal shows (carriage returns, cursor moves) and checks that the question and its
keys stay on screen while the bar moves on below it, then types a wrong key and an answer and checks that
the answer reached the decision log, the pool and MLflow.
"""

from __future__ import annotations

import fcntl
import io
import json
import os
import pty
import queue
import re
import select
import shutil
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import numpy as np
import pytest
from mlflow.tracking import MlflowClient
from test_judges import collect
from tqdm import tqdm

from magaisil.data.episode import AgentTrajectory
from magaisil.judges import ConsoleJudge, DecisionLog, Offer, make_judge
from magaisil.judges.keys import CHOICES, KEYS, key_list, parse_answer

ROOT = Path(__file__).resolve().parents[1]


def offer(offer_id: int = 0, eval_return: float = 6.0, demo_return: float = 5.0, follower: bool = False):
    steps = 4
    agent = "follower_0" if follower else "leader_0"
    traj = AgentTrajectory(
        agent=agent,
        group="follower" if follower else "leader",
        observations=np.zeros((steps, 8 if follower else 6), np.float32),
        actions=np.zeros(steps, np.int64),
        eval_rewards=np.full(steps, eval_return / steps, np.float32),
        positions=np.zeros((steps + 1, 2), np.float32),
        headings=np.zeros(steps + 1, np.float32),
        wall_distance=np.array([15.0, 12.5, 13.0, 14.0], np.float32),
        leader_distance=np.array([18.0, 19.0, 20.0, 21.0], np.float32) if follower else None,
        heading_deviation=np.radians([0.0, -9.0, 4.0, 0.0]).astype(np.float32) if follower else None,
    )
    return Offer(
        offer_id=offer_id,
        episode=offer_id // 2,
        agent=agent,
        group=traj.group,
        trajectory=traj,
        end_reason="success",
        success=True,
        demo_return=demo_return,
        demo_eval_rewards=[np.full(steps, demo_return / steps, np.float32)],
    )


class FeedStream:
    """A blocking input stream the test writes lines into."""

    def __init__(self, *lines: str) -> None:
        self.lines: queue.Queue = queue.Queue()
        for line in lines:
            self.lines.put(line)

    def readline(self) -> str:
        return self.lines.get()


def wait_for(predicate, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


# -------------------------------------------------------------------------------------------------- keys


def test_one_key_set_for_console_and_page():
    assert KEYS == {"a": "accept", "r": "reject", "s": "skip"}
    assert set(KEYS.values()) == set(CHOICES)
    assert key_list() == "a = accept, r = reject, s = skip"
    assert [parse_answer(t) for t in ("a", " R ", "Skip", "accept", "y", "n", "")] == [
        "accept",
        "reject",
        "skip",
        "accept",
        None,
        None,
        None,
    ]
    from magaisil.judges.browser.server import create_app  # the page is served with the same keys

    class Stub:
        token, host, closed = "t" * 20, "127.0.0.1", False

    page = create_app(Stub()).test_client().get("/?token=" + "t" * 20).get_data(as_text=True)
    (content,) = re.findall(r'name="magaisil-keys" content="([^"]*)"', page)
    assert json.loads(content.replace("&quot;", '"')) == KEYS


# ------------------------------------------------------------------------------------------ the judge


def test_console_judge_reads_answers_and_times_out():
    out = io.StringIO()
    feed = FeedStream("a\n", "maybe\n", "R\n", "s\n")
    judge = ConsoleJudge(timeout_s=0.3, input_stream=feed, output_stream=out)
    offers = [offer(i) for i in range(4)]
    offers[0].plot_path = "/tmp/episode_0.png"
    judge.offer(offers)
    decisions = collect(judge, 4)
    assert [(d.accepted, d.source) for d in decisions] == [
        (True, "console"),
        (False, "console"),  # "maybe" gets the list of keys and the question again, then "R"
        (None, "console"),  # skip
        (None, "timeout"),
    ]
    text = out.getvalue()
    question = (
        "[trainer] accept leader_0 of episode 0? a = accept, r = reject, s = skip (then Enter; 0.3 s)\n"
    )
    assert question in text
    assert "[trainer] 'maybe' is not a key; the keys are: a = accept, r = reject, s = skip\n" in text
    assert text.count("accept leader_0 of episode 0?") == 3  # offers 0, 1, and 1 again after "maybe"
    assert (
        "[trainer] leader_0 of episode 0: accepted (1 answered, 3 pending, 0 dropped, 0 timed out)\n" in text
    )
    assert (
        "no answer for leader_0 of episode 1: skipped (3 answered, 0 pending, 0 dropped, 1 timed out)" in text
    )
    assert "plot (trajectory and time series against the demonstrations): /tmp/episode_0.png" in text
    assert "[trainer] no answer for leader_0 of episode 1: skipped" in text
    feed.lines.put("r\n")  # a late answer to the timed-out prompt: discarded when the next prompt opens
    time.sleep(0.05)
    judge.offer([offer(4)])
    wait_for(lambda: "of episode 2?" in out.getvalue())
    feed.lines.put("a\n")
    assert [(d.offer_id, d.accepted, d.source) for d in collect(judge, 1)] == [(4, True, "console")]
    judge.close()
    feed.lines.put("")


def test_console_shows_no_returns_by_default():
    out = io.StringIO()
    judge = ConsoleJudge(timeout_s=5.0, input_stream=FeedStream("s\n", "s\n"), output_stream=out)
    judge.offer([offer(0, eval_return=6.25, demo_return=5.5), offer(1, 6.25, 5.5, follower=True)])
    collect(judge, 2)
    judge.close()
    text = out.getvalue()
    assert "[trainer] episode 0, leader_0 (leader): 4 steps, ended: success, closest wall 12.5 m\n" in text
    assert (
        "[trainer] episode 0, follower_0 (follower): 4 steps, ended: success, closest wall 12.5 m, "
        "mean distance to leader 19.5 m, max heading deviation 9 deg\n"
    ) in text
    assert "return" not in text and "6.25" not in text and "5.50" not in text


def test_console_shows_returns_with_the_option():
    out = io.StringIO()
    judge = ConsoleJudge(timeout_s=5.0, show_returns=True, input_stream=FeedStream("s\n"), output_stream=out)
    judge.offer([offer(0, eval_return=6.25, demo_return=5.5)])
    collect(judge, 1)
    judge.close()
    assert "          evaluation return 6.25 vs demonstrations 5.50 (+0.75)\n" in out.getvalue()


def test_show_returns_is_validated_and_configured():
    with pytest.raises(ValueError, match="ConsoleJudge: show_returns must be true or false, got 'yes'"):
        ConsoleJudge(show_returns="yes", input_stream=io.StringIO(""))
    judge = make_judge("console", show_returns=True, input_stream=io.StringIO(""))
    assert judge.show_returns is True
    judge.close()


def test_console_answers_are_logged_when_given_not_at_poll(tmp_path):
    """A person's answer is durable before training polls it: a crash in between must not lose it."""
    path = tmp_path / "decisions.jsonl"
    judge = ConsoleJudge(
        timeout_s=5.0, input_stream=FeedStream("a\n"), output_stream=io.StringIO(), decision_log=path
    )
    judge.offer([offer(7)])
    wait_for(lambda: bool(DecisionLog(path).read()))
    logged = DecisionLog(path).read()
    assert [(d.offer_id, d.accepted, d.source) for d in logged] == [(7, True, "console")]
    assert judge.poll() == logged  # handed over once, and not written a second time
    assert DecisionLog(path).read() == logged
    judge.close()


def test_console_judge_end_of_input():
    judge = ConsoleJudge(timeout_s=5.0, input_stream=io.StringIO("accept\n"), output_stream=io.StringIO())
    judge.offer([offer(0), offer(1), offer(2)])
    assert [(d.accepted, d.source) for d in collect(judge, 3)] == [
        (True, "console"),
        (None, "eof"),
        (None, "eof"),
    ]
    judge.close()


# ------------------------------------------------------------------------------------------ the screen


def screen(data: str) -> list[str]:
    """The rows a terminal shows after receiving ``data`` (CR, LF, backspace, cursor up/down, erase).

    LF is sent as CR LF, as a terminal's default ``onlcr`` does."""
    data = data.replace("\n", "\r\n")
    rows: list[list[str]] = [[]]
    r = c = 0
    i = 0
    while i < len(data):
        ch = data[i]
        if ch == "\x1b":
            m = re.match(r"\x1b\[([0-9;?]*)([A-Za-z])", data[i:])
            if m is None:
                i += 1
                continue
            n = int(m.group(1)) if m.group(1).isdigit() else 1
            if m.group(2) == "A":
                r = max(0, r - n)
            elif m.group(2) == "B":
                r += n
            elif m.group(2) == "K":
                del rows[r][c:]
            i += m.end()
            while len(rows) <= r:
                rows.append([])
            continue
        if ch == "\r":
            c = 0
        elif ch == "\n":
            r += 1
            while len(rows) <= r:
                rows.append([])
        elif ch == "\b":
            c = max(0, c - 1)
        elif ch >= " ":
            row = rows[r]
            row.extend(" " * (c + 1 - len(row)))
            row[c] = ch
            c += 1
        i += 1
    return ["".join(row).rstrip() for row in rows]


def test_screen_replays_carriage_returns():
    assert screen("ab\rX\nq\x1b[Aw") == ["Xw", "q"]
    # a prompt without a newline is overwritten by the bar's next redraw: what the old console did
    assert screen("accept? [y/n/s]: \r  8/16 [00:02]") == ["  8/16 [00:02]]:"]


def test_prompt_is_printed_above_a_progress_bar():
    out = io.StringIO()
    bar = tqdm(total=16, file=out, ncols=60, mininterval=0, desc="train")
    judge = ConsoleJudge(timeout_s=5.0, input_stream=FeedStream(), output_stream=out)
    judge.offer([offer(0)])
    wait_for(lambda: "of episode 0?" in out.getvalue())
    for _ in range(3):
        bar.update(2)  # the bar moves on while the question waits
    shown = screen(out.getvalue())
    bar.close()
    judge.close()
    question = "[trainer] accept leader_0 of episode 0? a = accept, r = reject, s = skip (then Enter; 5 s)"
    assert question in shown
    assert shown[-1].startswith("train:  38%") and "6/16" in shown[-1]  # the bar is drawn below it


# --------------------------------------------------------------------------- a person at a terminal


def test_console_trainer_in_a_terminal_through_the_training_loop(tmp_path, empty_db):
    shutil.copy(empty_db, tmp_path / "mlflow.db")
    run_dir = tmp_path / "run"
    overrides = [
        "algo=magaisil",
        "trainer=console",
        "trainer.timeout_s=120",
        "trainer.offer_failed=true",  # episode 0 is asked even if it crashes
        "trainer.max_pending=4",  # the queue fills while leader_0 of episode 0 waits: drops are shown
        "trainer.on_full=drop_oldest",  # not the paced default, which waits for the person first
        "episodes=24",
        "num_envs=4",
        "rollout_steps=16",
        "checkpoint_every=2",
        "torch_threads=1",
        "progress=true",
        "task.goal=[40.0,0.0]",
        "algo.pool_capacity=400",
        "algo.discriminator.batch_size=64",
        "algo.bc_batch_size=64",
        "algo.bc_warmstart_steps=10",
        "algo.bc_on_swap_steps=5",
        "plot_every=0",
        f"run_dir={run_dir}",
        f"mlflow.tracking_uri=sqlite:///{tmp_path}/mlflow.db",
    ]
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 50, 220, 0, 0))
    env = os.environ | {"PYTHONPATH": str(ROOT), "COLUMNS": "220"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "magaisil.train", *overrides],
        stdin=slave,
        stdout=slave,
        stderr=slave,
        cwd=tmp_path,
        env=env,
        start_new_session=True,
    )
    os.close(slave)
    received = bytearray()

    def read(until, timeout: float = 120.0) -> None:
        """Take in what the process writes until ``until()`` holds; fail showing the screen if never."""
        deadline = time.monotonic() + timeout
        while not until():
            left = deadline - time.monotonic()
            assert left > 0, "timed out; the screen:\n" + "\n".join(now())
            if select.select([master], [], [], min(left, 0.2))[0]:
                try:
                    data = os.read(master, 65536)
                except OSError:  # EIO: the process has closed the terminal
                    data = b""
                if not data:
                    proc.wait(60)
                    assert until(), "the process ended first; the screen:\n" + "\n".join(now())
                    return
                received.extend(data)

    def now() -> list[str]:
        return screen(received.decode("utf-8", "replace"))

    def bar_episodes() -> int:
        counts = [int(m) for m in re.findall(r"(\d+)/24 \[", received.decode("utf-8", "replace"))]
        return counts[-1] if counts else 0

    question = "[trainer] accept leader_0 of episode 0? a = accept, r = reject, s = skip (then Enter; 120 s)"
    try:
        read(lambda: question in "\n".join(now()))
        asked_at = bar_episodes()
        read(lambda: bar_episodes() >= max(asked_at, 4) + 4)  # the bar was redrawn at least one batch on
        shown = now()
        assert question in shown  # still on screen, unanswered
        assert "ep" in shown[-1] and "/24 [" in shown[-1]  # the bar below it
        assert not any("return" in row for row in shown)  # no evaluation figures by default
        drops = [row for row in shown if "dropped unseen" in row]
        assert drops and "[trainer] queue full (4 waiting): " in drops[0]  # a drop is never silent
        assert re.search(r"\(0 answered, 3 pending, [1-9]\d* dropped, 0 timed out\)", drops[-1])
        assert re.search(r"ans=0, pend=\d+, drop=[1-9]\d*, tout=0", shown[-1])  # and on the bar
        os.write(master, b"x\n")
        read(
            lambda: any(
                "'x' is not a key; the keys are: a = accept, r = reject, s = skip" in r for r in now()
            )
        )
        os.write(master, b"a\n")
        read(lambda: any("[trainer] leader_0 of episode 0: accepted" in r for r in now()))
        read(lambda: proc.poll() is not None, timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(master)
    assert proc.returncode == 0, "\n".join(now())

    log = DecisionLog(run_dir / "decisions.jsonl").read()
    answered = [d for d in log if d.source == "console"]
    assert [(d.offer_id, d.agent, d.accepted) for d in answered] == [(0, "leader_0", True)]
    assert answered[0].shown_at < answered[0].answered_at  # the workload of a session, in seconds
    log = [answered[0]] + [d for d in log if d.source != "console"]
    assert all(d.accepted is None for d in log[1:])  # nothing else was answered
    c = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    (r,) = c.search_runs([c.get_experiment_by_name("task1").experiment_id])
    last = {
        k: max(c.get_metric_history(r.info.run_id, k), key=lambda m: m.step).value
        for k in (
            "judge.accepted",
            "pool.fill_leader",
            "pool.fill_follower",
        )
    }
    length0 = min(c.get_metric_history(r.info.run_id, "episode.length"), key=lambda m: m.step).value
    # the answer was applied: episode 0's leader is in the pool, pair for pair, and nothing else
    assert last == {"judge.accepted": 1.0, "pool.fill_leader": length0, "pool.fill_follower": 0.0}
