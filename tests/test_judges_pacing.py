"""What a full queue does (magaisil/judges/pace.py): the paced default waits while the person answers and
drops once they have stepped away, for the console and the review page alike. The rule is checked on a fake
clock (a scripted session at 4 s a prompt: how many offers it loses), then through both judges' threads.
The measurement with real training is benchmarks/console_pacing.py."""

from __future__ import annotations

import io
import threading
from collections import deque

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from test_judges_browser import TOKEN, offers_of, post
from test_judges_console import FeedStream, offer, wait_for

from magaisil.judges import ConsoleJudge, make_judge
from magaisil.judges.asking import split_trainer_config
from magaisil.judges.browser import BrowserJudge
from magaisil.judges.pace import ON_FULL, Presence, when_full
from magaisil.train import CONF_DIR


class Clock:
    """A clock the test moves."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_the_paced_rule_waits_while_the_person_answers_and_drops_once_they_are_away():
    clock = Clock()
    presence = Presence(60.0, clock)
    assert when_full("pace", presence) == "wait"  # nothing shown yet
    presence.shown()
    clock.now = 59.9
    assert when_full("pace", presence) == "wait"
    presence.shown()  # a later question does not restart the person's time: only an answer does
    clock.now = 60.0
    assert when_full("pace", presence) == "drop"
    presence.answered()
    clock.now = 119.9
    assert when_full("pace", presence) == "wait"
    clock.now = 120.0
    assert when_full("pace", presence) == "drop"
    assert {when_full("drop_oldest", presence), when_full("wait", presence)} == {"drop", "wait"}
    clock.now = 0.0  # whatever the person does, the other two never change
    assert (when_full("drop_oldest", presence), when_full("wait", presence)) == ("drop", "wait")
    assert ON_FULL[0] == "pace"


@pytest.mark.parametrize("bad", [0, -1.0, float("inf"), float("nan"), True, "60"])
def test_away_s_fails_in_one_line_naming_the_field(bad):
    with pytest.raises(ValueError, match=r"^trainer\.away_s must be a finite number of seconds > 0, got "):
        Presence(bad)
    with pytest.raises(ValueError, match=r"^trainer\.away_s must be"):
        ConsoleJudge(away_s=bad, input_stream=io.StringIO(""))


def session(on_full: str, think_s: float, offers: int = 400, every_s: float = 0.5, away_at: float = 1e9):
    """A scripted session on a fake clock: training makes one offer every ``every_s`` seconds unless the
    full queue (16 behind the one on screen) makes it wait, re-checking the rule every 0.1 s as it waits;
    the person answers each question ``think_s`` seconds after it came on screen, until ``away_at``.
    Returns (answered, dropped, still waiting when training ends, when it ends)."""
    clock, inf = Clock(), float("inf")
    presence = Presence(60.0, clock)
    queue: deque[int] = deque()
    due: float | None = None  # when the question on screen is answered (inf: never, the person left)
    answered = dropped = made = 0
    next_offer = every_s

    def show() -> float | None:
        if due is not None or not queue:
            return due
        queue.popleft()
        presence.shown()
        return clock.now + think_s if clock.now + think_s < away_at else inf

    while made < offers:
        event = min(next_offer, inf if due is None else due)
        clock.now = event if event > clock.now else min(clock.now + 0.1, inf if due is None else due)
        if due is not None and clock.now >= due:
            answered, due = answered + 1, None
            presence.answered()
        due = show()
        if clock.now >= next_offer:
            if len(queue) >= 16 and when_full(on_full, presence) == "drop":
                queue.popleft()
                dropped += 1
            if len(queue) < 16:
                queue.append(made)
                made, next_offer = made + 1, clock.now + every_s
            due = show()
    return answered, dropped, len(queue), clock.now


def test_at_four_seconds_a_prompt_the_paced_default_drops_nothing():
    """Training eight times faster than the person: drop_oldest (the former default) loses most offers;
    pace loses none to the queue, and the run takes the person's time instead."""
    answered, dropped, waiting, end = session("drop_oldest", think_s=4.0)
    assert (answered, dropped, waiting) == (49, 334, 16) and end == 200.0  # 400 offers at 0.5 s each
    answered, dropped, waiting, end = session("pace", think_s=4.0)
    assert (answered, dropped, waiting) == (383, 0, 16)  # and one on screen: 400
    assert end >= 383 * 4.0  # training kept the person's pace
    assert session("pace", think_s=1.0)[:3] == (383, 0, 16)
    assert session("wait", think_s=4.0)[:3] == (383, 0, 16)  # the paper's "judge every episode"
    assert session("drop_oldest", think_s=1.0)[:3] == (199, 184, 16)


def test_a_person_who_steps_away_stalls_training_for_away_s_only():
    answered, dropped, waiting, end = session("pace", think_s=4.0, away_at=100.0)
    assert (answered, dropped, waiting) == (24, 359, 16)  # nothing answered after t = 100 s
    # after the last answer (t = 96 s) training waits 60 s, then drops the oldest each time it is full:
    # the 359 offers left take 0.5 s each from t = 156 s
    assert 156.0 + 359 * 0.5 <= end < 156.0 + 359 * 0.5 + 1.0


def test_the_console_waits_while_answered_and_drops_once_the_person_is_away():
    out, feed = io.StringIO(), FeedStream()
    judge = ConsoleJudge(max_pending=1, away_s=60.0, input_stream=feed, output_stream=out)
    try:
        judge.offer([offer(0)])
        wait_for(lambda: "of episode 0?" in out.getvalue())
        judge.offer([offer(1)])  # fills the queue
        blocked = threading.Thread(target=judge.offer, args=([offer(2)],), daemon=True)
        blocked.start()
        blocked.join(timeout=0.3)
        assert blocked.is_alive()  # the person's first question is recent: training waits, drops nothing
        assert (
            "[trainer] queue full (1 waiting): training waits for your answers (trainer.on_full=pace; after "
            in (out.getvalue())
        )
        feed.lines.put("a\n")  # the answer makes room
        blocked.join(timeout=10)
        assert not blocked.is_alive()
        assert judge.pace.by_source["dropped"] == 0
    finally:
        judge.close()
        feed.lines.put("")
    away = ConsoleJudge(max_pending=1, away_s=0.3, input_stream=FeedStream(), output_stream=io.StringIO())
    try:
        away.offer([offer(0)])
        wait_for(lambda: away.presence.since is not None)
        away.offer([offer(1)])
        away.offer([offer(2)])  # nobody answers: once 0.3 s pass the oldest waiting offer goes
        assert [(d.offer_id, d.source) for d in away.poll()] == [(1, "dropped")]
    finally:
        away.close()


def test_an_answer_keeps_the_person_present_on_the_console():
    """Long after the first question, the person's latest answer is what keeps training waiting."""
    clock, out, feed = Clock(), io.StringIO(), FeedStream()
    judge = ConsoleJudge(max_pending=1, away_s=60.0, input_stream=feed, output_stream=out)
    judge.presence.clock = clock
    try:
        judge.offer([offer(0)])
        wait_for(lambda: "of episode 0?" in out.getvalue())
        clock.now = 100.0  # the first question was shown at 0: by itself the person would count as away
        feed.lines.put("a\n")
        wait_for(lambda: judge.pace.by_source["console"] == 1)
        judge.offer([offer(2)])  # episode 1, shown at once: the queue is empty
        wait_for(lambda: "of episode 1?" in out.getvalue())
        judge.offer([offer(4)])  # fills the queue
        blocked = threading.Thread(target=judge.offer, args=([offer(6)],), daemon=True)
        blocked.start()
        blocked.join(timeout=0.3)
        assert blocked.is_alive() and judge.pace.by_source["dropped"] == 0  # answered at 100: present
        clock.now = 160.0  # 60 s after that answer: away, so the oldest waiting offer goes
        blocked.join(timeout=10)
        assert not blocked.is_alive()
        assert [(d.offer_id, d.source) for d in judge.poll()] == [(0, "console"), (4, "dropped")]
    finally:
        judge.close()
        feed.lines.put("")


def test_the_review_page_waits_while_answered_and_drops_the_oldest_once_away():
    judge = BrowserJudge(token=TOKEN, max_pending=2, show_at_once=1, away_s=0.5)
    try:
        client = judge.app.test_client()
        ep0, ep1, ep2, ep3 = offers_of(0, 1, 2, 3)
        judge.offer(ep0)
        judge.offer(ep1)  # waits behind episode 0: the queue is full
        assert post(client, 0, "accept").status_code == 200
        done = threading.Event()
        worker = threading.Thread(target=lambda: (judge.offer(ep2), done.set()), daemon=True)
        worker.start()
        assert post(client, 1, "reject").status_code == 200  # episode 0 done: episode 1 comes on
        assert done.wait(10)
        assert [d.source for d in judge.poll()] == ["browser", "browser"]  # nothing dropped
        judge.offer(ep3)  # 1 on screen, 2 waits; nobody answers: after 0.5 s episode 2 (oldest) goes
        dropped = [(d.offer_id, d.source) for d in judge.poll()]
        assert dropped == [(4, "dropped"), (5, "dropped")]
    finally:
        judge.close()


@pytest.mark.parametrize("name", ["console", "browser"])
def test_both_people_facing_trainers_pace_by_default(name):
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose(config_name="train", overrides=[f"trainer={name}"])
    _, args = split_trainer_config(OmegaConf.to_container(cfg.trainer, resolve=True))
    extra = {"input_stream": io.StringIO("")} if name == "console" else {}
    judge = make_judge(args.pop("name"), **args, **extra)
    try:
        assert judge.on_full == "pace" and judge.presence.away_s == 60.0
    finally:
        judge.close()
