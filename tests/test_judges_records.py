"""The decision log's optional learned-judge field (magaisil/judges/records.py): a probability
survives the JSON round trip bit for bit, is absent from the lines of runs without a learned judge, and
logs written before it existed still read."""

import json

import numpy as np

from magaisil.data.episode import AgentTrajectory
from magaisil.judges.base import Offer
from magaisil.judges.records import Decision, DecisionLog


def offer(audit: float | None) -> Offer:
    traj = AgentTrajectory(
        agent="follower_0",
        group="follower",
        observations=np.zeros((1, 8), np.float32),
        actions=np.zeros(1, np.int64),
        eval_rewards=np.zeros(1, np.float32),
        positions=np.zeros((2, 2), np.float32),
        headings=np.zeros(2, np.float32),
        wall_distance=np.full(1, 15.0, np.float32),
    )
    return Offer(7, 3, "follower_0", "follower", traj, "success", True, 1.0, [], audit=audit)


def test_probabilities_round_trip_exactly_and_are_absent_without_a_learned_judge(tmp_path):
    p = float(np.nextafter(0.9, 1.0))  # a value whose shortest repr has 17 digits
    learned = Decision.for_offer(offer(None), True, "learned", probability=p)
    audited = Decision.for_offer(offer(0.3), False, "browser", 10.0, 12.5)  # carries the guess along
    plain = Decision.for_offer(offer(None), None, "timeout")
    log = DecisionLog(tmp_path / "decisions.jsonl")
    log.append([learned, audited, plain])
    assert DecisionLog(log.path).read() == [learned, audited, plain]
    assert (learned.probability, audited.probability, plain.probability) == (p, 0.3, None)
    lines = [json.loads(line) for line in log.path.read_text().splitlines()]
    assert [("probability" in line) for line in lines] == [True, True, False]


def test_a_log_from_before_the_field_still_reads(tmp_path):
    path = tmp_path / "decisions.jsonl"
    old = {"offer_id": 0, "episode": 0, "agent": "leader_0", "group": "leader", "accepted": True}
    path.write_text(json.dumps(old | {"source": "console"}) + "\n")
    (decision,) = DecisionLog(path).read()
    assert decision.probability is None and decision.shown_at is None and decision.accepted is True
