"""Judges' safeguards pinned by behaviour: each test fails when its rule is changed, not when a message's
wording is. The review page's full queue drops the oldest waiting episode; the learned judge starts deciding
a group at ``min_labels`` answers, not before; and it accepts or rejects only past its configured
threshold."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_judges_browser import TOKEN, offers_of, state
from test_judges_learned import labelled, synthetic

from magaisil.data.episode import AgentTrajectory
from magaisil.judges.browser import BrowserJudge
from magaisil.judges.features import summarize
from magaisil.judges.learned import LearnedConfig, LearnedJudge


def test_a_full_review_queue_drops_the_oldest_waiting_episode_not_the_newest():
    judge = BrowserJudge(token=TOKEN, max_pending=4, show_at_once=1, on_full="drop_oldest")
    try:
        ep0, ep1, ep2, ep3 = offers_of(0, 1, 2, 3)
        for offers in (ep0, ep1, ep2):  # 0 on screen; 1 and 2 wait (4 offers: full)
            judge.offer(offers)
        assert judge.poll() == []
        judge.offer(ep3)
        assert [(d.episode, d.offer_id, d.source) for d in judge.poll()] == [
            (1, 2, "dropped"),
            (1, 3, "dropped"),
        ]
        s = state(judge.app.test_client())
        assert s["head"]["episode"] == 0 and s["queue"]["waiting_episodes"] == [2, 3]
    finally:
        judge.close()


@pytest.mark.parametrize("min_labels", [7, 12])
def test_the_learned_judge_decides_a_group_from_min_labels_answers_on(min_labels):
    cfg = LearnedConfig(enabled=True, min_labels=min_labels, min_each=2)
    judge = LearnedJudge(cfg)
    rng = np.random.default_rng(5)
    answers = [True, False] * min_labels  # both kinds from the start: only the count gates it
    for n, accepted in enumerate(answers[: min_labels - 1], start=1):
        judge.learn(synthetic(rng, accepted), accepted)
        assert not judge.ready("follower") and not judge.decides("follower"), f"ready after {n} answers"
    judge.learn(synthetic(rng, answers[min_labels - 1]), answers[min_labels - 1])
    assert judge.ready("follower") and judge.decides("follower")
    assert not judge.ready("leader")  # per group


def test_min_labels_answers_of_one_kind_are_not_enough():
    judge = LearnedJudge(LearnedConfig(enabled=True, min_labels=7, min_each=2))
    rng = np.random.default_rng(6)
    for accepted in [True] * 6 + [False]:  # 7 answers, 1 reject < min_each
        judge.learn(synthetic(rng, accepted), accepted)
    assert not judge.ready("follower")
    judge.learn(synthetic(rng, False), False)
    assert judge.ready("follower")


def learned_with(threshold: float) -> LearnedJudge:
    """A learned judge trained on the same 40 answers (its models do not depend on the threshold)."""
    judge = LearnedJudge(LearnedConfig(enabled=True, threshold=threshold), seed=0)
    for traj, y in labelled(40, seed=100):
        judge.learn(traj, y)
    return judge


def between(good: AgentTrajectory, bad: AgentTrajectory, share: float) -> AgentTrajectory:
    """A trajectory whose plotted series lie ``share`` of the way from ``bad``'s to ``good``'s."""

    def mix(g: np.ndarray, b: np.ndarray) -> np.ndarray:
        return (b + share * (g - b)).astype(np.float32)

    return dataclasses.replace(
        good,
        wall_distance=mix(good.wall_distance, bad.wall_distance),
        leader_distance=mix(good.leader_distance, bad.leader_distance),
        heading_deviation=mix(good.heading_deviation, bad.heading_deviation),
    )


def test_it_accepts_and_rejects_only_past_the_configured_threshold():
    """Offers its ensemble agrees on (every member on one side of 0.5), at thresholds 0.005 below and above
    their score: decided past the threshold, asked short of it, on both sides, none the default 0.9."""
    rng = np.random.default_rng(9)
    good, bad = synthetic(rng, True), synthetic(rng, False)
    likely, unlikely = between(good, bad, 0.75), between(good, bad, 0.25)  # scored ~0.92 and ~0.13
    probe = learned_with(0.9)
    members = {
        name: probe.model("follower").members(summarize(t)[None])[0]
        for name, t in (("likely", likely), ("unlikely", unlikely))
    }
    assert members["likely"].min() >= 0.5 and members["unlikely"].max() < 0.5
    p, q = probe.assess(likely).probability, probe.assess(unlikely).probability
    assert 0.6 < p - 0.005 and p + 0.005 < 0.99 and 0.6 < 1 - q - 0.005 and 1 - q + 0.005 < 0.99
    assert learned_with(p - 0.005).assess(likely).verdict is True
    assert learned_with(p + 0.005).assess(likely).verdict is None  # just short of it: asked
    assert learned_with(1 - q - 0.005).assess(unlikely).verdict is False  # q <= 1 - threshold
    assert learned_with(1 - q + 0.005).assess(unlikely).verdict is None
    both = learned_with(min(p, 1 - q) - 0.005)
    assert (both.assess(likely).verdict, both.assess(unlikely).verdict) == (True, False)
