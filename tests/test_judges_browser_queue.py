"""The review page's queue on its own: no lock, no log, no server (the judge's behaviour is in
test_judges_browser.py)."""

import time

from test_judges_browser import offers_of

from magaisil.judges.base import Decision
from magaisil.judges.browser.queue import ReviewQueue, by_episode


def facts(items):
    return [{"offer_id": o.offer_id} for o in items]


def test_the_oldest_episodes_are_on_screen_and_the_rest_wait():
    q = ReviewQueue(show_at_once=2, max_pending=2, timeout_s=None)
    ep0, ep1, ep2, ep3 = offers_of(0, 1, 2, 3)
    for items in (ep0, ep1, ep2):
        q.add(items, facts(items))
    assert list(q.shown) == [0, 1] and q.waiting_episodes() == [2] and q.waiting_offers() == 2
    assert q.latest_episode == 2 and q.full_for(3, len(ep3)) and not q.full_for(1, 5)
    assert [d.offer_id for d in q.unanswered("dropped", episode=2)] == [4, 5]
    assert q.pending_episodes() == [0, 1, 2] and q.time_left(0) is None


def test_settling_an_episode_brings_the_next_on_and_answers_repeats():
    q = ReviewQueue(show_at_once=1, max_pending=4, timeout_s=None)
    ep0, ep1 = offers_of(0, 1)
    for items in (ep0, ep1):
        q.add(items, facts(items))
    answers = [Decision.for_offer(o, True, "browser") for o in ep0]
    q.settle(answers[:1])
    assert list(q.shown) == [0] and 0 in q.facts  # the episode stays whole until its last offer
    q.settle(answers[1:])
    assert list(q.shown) == [1] and 0 not in q.facts and 0 not in q.episodes
    fresh, repeats = q.sort(ep0 + ep1)
    assert fresh == [] and repeats == answers  # pending offers are neither new nor repeats


def test_the_episode_on_screen_times_out_with_the_time_it_came_on():
    q = ReviewQueue(show_at_once=1, max_pending=4, timeout_s=0.05)
    (ep0, ep1) = offers_of(0, 1)
    for items in (ep0, ep1):
        q.add(items, facts(items))
    assert q.expired() == []
    time.sleep(0.06)
    expired = q.expired()
    assert [d.offer_id for d in expired] == [0, 1] and {d.source for d in expired} == {"timeout"}
    assert {d.shown_at for d in expired} == {q.shown_at(0)} and q.time_left(0) == 0.0
    assert q.shown_at(1) is None


def test_offers_are_grouped_by_episode_in_arrival_order():
    ep0, ep1 = offers_of(0, 1)
    groups = by_episode([ep1[0], ep0[0], ep1[1]])
    assert [(e, [o.offer_id for o in items]) for e, items in groups] == [(1, [2, 3]), (0, [0])]
