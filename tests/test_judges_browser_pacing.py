"""The review page's pacing: several episodes on screen at once, counts of answered, pending,
dropped and timed-out offers, shown/answered times in the log, a header that does not lag the queue."""

import copy
import logging
import time

from test_judges_browser import REPORT, TOKEN, log_lines, offers_of, post, state

from magaisil.judges.browser import BrowserJudge


def test_several_episodes_on_screen_and_never_dropped(tmp_path, caplog):
    judge = BrowserJudge(
        token=TOKEN, max_pending=2, show_at_once=3, on_full="drop_oldest", decision_log=tmp_path / "d.jsonl"
    )
    try:
        client = judge.app.test_client()
        with caplog.at_level(logging.WARNING, logger="magaisil.judges.browser.judge"):
            for offers in offers_of(*range(6)):  # 3 on screen, 2 offers (one episode) wait, 2 dropped
                judge.offer(offers)
        s = state(client)
        assert [e["episode"] for e in s["shown"]] == [0, 1, 2] and s["head"]["episode"] == 0
        assert s["queue"]["waiting_episodes"] == [5] and s["queue"]["waiting_offers"] == 2
        assert "dropped episode 3" in caplog.text and "dropped episode 4" in caplog.text
        assert s["decisions"]["pace"] == {"answered": 0, "pending": 8, "dropped": 4, "timeout": 0}
        assert post(client, 2, "accept").status_code == 200  # an agent of the second column, directly
        s = state(client)
        assert [e["episode"] for e in s["shown"]] == [0, 1, 2]  # episode 1 still has its follower
        assert [a["outcome"] for a in s["shown"][1]["agents"]] == ["accepted", "pending"]
        for offer_id in (0, 1):
            post(client, offer_id, "reject")
        assert [e["episode"] for e in state(client)["shown"]] == [1, 2, 5]  # the waiting one came on
        assert state(client)["decisions"]["pace"] == {"answered": 3, "pending": 5, "dropped": 4, "timeout": 0}
    finally:
        judge.close()


def test_decisions_carry_when_they_were_shown_and_answered(tmp_path):
    judge = BrowserJudge(token=TOKEN, timeout_s=0.3, show_at_once=2, decision_log=tmp_path / "d.jsonl")
    try:
        client = judge.app.test_client()
        before = time.time()
        judge.offer(offers_of(0)[0])
        time.sleep(0.05)
        assert post(client, 0, "accept").status_code == 200
        time.sleep(0.4)
        judge.poll()  # episode 0's follower has timed out
        (answer, timeout) = log_lines(tmp_path / "d.jsonl")
        assert answer["source"] == "browser" and before <= answer["shown_at"] < answer["answered_at"]
        assert answer["answered_at"] - answer["shown_at"] >= 0.05
        assert (timeout["source"], timeout["shown_at"], timeout["answered_at"]) == (
            "timeout",
            answer["shown_at"],
            None,
        )
    finally:
        judge.close()


def test_header_counts_the_queued_episodes_not_only_the_last_report():
    judge = BrowserJudge(token=TOKEN)
    report = copy.deepcopy(REPORT) | {"episodes": 8, "budget": 40}
    judge.report_progress(report)
    for offers in offers_of(*range(8, 13)):  # training offered episodes 8-12 before its next report
        judge.offer(offers)
    progress = state(judge.app.test_client())["progress"]
    judge.close()
    assert progress["episodes"] == 8 and progress["episodes_finished"] == 13


def test_policy_line_reads_as_a_sentence(tmp_path, caplog):
    with caplog.at_level(logging.INFO, logger="magaisil.judges.browser.judge"):
        judge = BrowserJudge(token=TOKEN, on_full="wait")
        judge.close()
    assert "training waits until you decide" in caplog.text
    assert "training pauses training" not in caplog.text


def test_show_at_once_is_validated():
    for bad in (0, 10, True, 2.5):
        try:
            BrowserJudge(token=TOKEN, show_at_once=bad)
        except ValueError as err:
            assert "show_at_once must be an int in [1, 9]" in str(err)
        else:
            raise AssertionError(f"show_at_once={bad!r} was accepted")
