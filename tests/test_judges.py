import copy
import inspect
import io
import math
import os
import queue
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from tensordict import TensorDict

from magaisil.data.demos import DemoStore
from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.judges import (
    JUDGES,
    Decision,
    DecisionLog,
    Offer,
    QueuedJudge,
    SimulatedJudge,
    make_judge,
    make_offers,
)
from magaisil.judges.asking import AskPolicy, split_trainer_config
from magaisil.judges.base import Judge
from magaisil.judges.desk import OfferDesk
from magaisil.judges.simulated import bradley_terry, myopic_return
from magaisil.training import interrupt
from magaisil.training.interrupt import StopOnSignals

CONF = Path(__file__).resolve().parents[1] / "conf" / "trainer"


def trajectory(rewards: list[float], agent: str = "leader_0") -> AgentTrajectory:
    t = len(rewards)
    return AgentTrajectory(
        agent=agent,
        group=agent.split("_")[0],
        observations=np.zeros((t, 6), np.float32),
        actions=np.zeros(t, np.int64),
        eval_rewards=np.asarray(rewards, np.float32),
        positions=np.zeros((t + 1, 2), np.float32),
        headings=np.zeros(t + 1, np.float32),
        wall_distance=np.full(t, 15.0, np.float32),
    )


def offer(
    rewards: list[float],
    demo_return: float,
    success: bool = True,
    offer_id: int = 0,
    demo_rewards: list[list[float]] | None = None,
) -> Offer:
    return Offer(
        offer_id=offer_id,
        episode=offer_id // 2,
        agent="leader_0",
        group="leader",
        trajectory=trajectory(rewards),
        end_reason="success" if success else "leader_wall",
        success=success,
        demo_return=demo_return,
        demo_eval_rewards=[np.asarray(r, np.float32) for r in (demo_rewards or [[demo_return]])],
        plot_path=None,
    )


def accepted(judge, offers: list[Offer]) -> list[bool | None]:
    judge.offer(offers)
    return [d.accepted for d in judge.poll()]


def collect(judge, n: int, timeout: float = 5.0) -> list[Decision]:
    out: list[Decision] = []
    deadline = time.monotonic() + timeout
    while len(out) < n and time.monotonic() < deadline:
        out += judge.poll()
        time.sleep(0.005)
    assert len(out) == n, out
    return out


def binomial_tolerance(n: int, p: float, sds: float = 4.0) -> float:
    return sds * math.sqrt(n * p * (1 - p))


# ------------------------------------------------------------------------------------------ simulated


def test_rational_judge_decisions():
    judge = SimulatedJudge()
    offers = [
        offer([1.0, 2.0, 3.0], demo_return=5.0, offer_id=0),  # 6 > 5: accept
        offer([1.0, 1.0], demo_return=5.0, offer_id=1),  # 2 < 5: reject
        offer([2.5, 2.5], demo_return=5.0, offer_id=2),  # 5 does not beat 5: reject
        offer([9.0, 9.0], demo_return=5.0, success=False, offer_id=3),  # crashed: reject
    ]
    judge.offer(offers)
    assert judge.pending() == 4
    decisions = judge.poll()
    assert [d.accepted for d in decisions] == [True, False, False, False]
    assert [d.offer_id for d in decisions] == [0, 1, 2, 3]
    assert all(d.source == "simulated" and d.agent == "leader_0" for d in decisions)
    assert judge.pending() == 0 and judge.poll() == []


def test_mistake_rate_matches_epsilon():
    judge = SimulatedJudge(epsilon=0.2, seed=1)
    n = 2000
    answers = accepted(judge, [offer([6.0], 5.0, offer_id=i) for i in range(n)])
    flips = answers.count(False)
    assert abs(flips - 0.2 * n) < binomial_tolerance(n, 0.2)
    crashed = accepted(judge, [offer([6.0], 5.0, success=False, offer_id=i) for i in range(200)])
    assert crashed == [False] * 200  # noise never rescues a crash


def test_stochastic_acceptance_matches_bradley_terry():
    p = math.exp(0.5 * 3) / (math.exp(0.5 * 3) + math.exp(0.5 * 1))  # = sigmoid(1) = 0.7311
    assert bradley_terry(0.5, 3.0, 1.0) == pytest.approx(p)
    assert bradley_terry(1.0, 1000.0, 0.0) == 1.0 and bradley_terry(1.0, -1000.0, 0.0) == 0.0
    assert bradley_terry(0.0, 3.0, 1.0) == 0.5
    judge = SimulatedJudge(beta=0.5, seed=2)
    n = 2000
    answers = accepted(judge, [offer([1.0, 2.0], 1.0, offer_id=i) for i in range(n)])
    assert abs(answers.count(True) - p * n) < binomial_tolerance(n, p)


def test_myopic_discounts_early_steps():
    assert myopic_return(np.array([1.0, 1.0, 1.0]), 0.5) == pytest.approx(0.25 + 0.5 + 1.0)
    # agent: all reward early (return 5); demos: all reward late (return 4)
    case = offer([5.0, 0.0, 0.0], demo_return=4.0, demo_rewards=[[0.0, 0.0, 4.0]])
    assert accepted(SimulatedJudge(gamma=1.0), [case]) == [True]
    assert SimulatedJudge(gamma=0.5).returns(case) == pytest.approx((5 * 0.25, 4.0))
    assert accepted(SimulatedJudge(gamma=0.5), [case]) == [False]
    two_demos = offer([0.0, 2.0], demo_return=2.0, demo_rewards=[[2.0, 0.0], [0.0, 2.0, 0.0]])
    # agent 2; demos (2 * 0.5 + 0) and (2 * 0.5): mean 1 -> accept, although 2 does not beat 2
    assert SimulatedJudge(gamma=0.5).returns(two_demos) == pytest.approx((2.0, 1.0))
    assert accepted(SimulatedJudge(gamma=0.5), [two_demos]) == [True]


def test_skip_gives_no_answer_when_both_returns_are_low():
    judge = SimulatedJudge(skip_threshold=10.0)
    answers = accepted(judge, [offer([5.0], 4.0), offer([12.0], 4.0), offer([3.0], 11.0)])
    assert answers == [None, True, False]


def test_simulated_state_round_trip():
    judge = SimulatedJudge(beta=1.0, epsilon=0.3, seed=5)
    accepted(judge, [offer([1.0], 1.0, offer_id=i) for i in range(10)])
    twin = SimulatedJudge(beta=1.0, epsilon=0.3, seed=99)
    twin.load_state_dict(judge.state_dict())
    batch = [offer([1.0], 1.0, offer_id=i) for i in range(50)]
    assert accepted(judge, batch) == accepted(twin, batch)


def test_simulated_rejects_bad_arguments():
    with pytest.raises(ValueError, match=r"gamma must lie in \(0, 1\]"):
        SimulatedJudge(gamma=0.0)
    with pytest.raises(ValueError, match=r"epsilon must lie in \[0, 1\]"):
        SimulatedJudge(epsilon=1.5)
    with pytest.raises(ValueError, match="beta"):
        SimulatedJudge(beta=-1.0)


# ------------------------------------------------------------------------------------------ queue


class GatedJudge(QueuedJudge):
    """Accepts each offer once the test hands out a permit; reports which offer it is working on."""

    def __init__(self, **kwargs) -> None:
        self.started: queue.Queue = queue.Queue()
        self.permits = threading.Semaphore(0)
        super().__init__(**kwargs)

    def _decide(self, offer: Offer) -> Decision:
        self.started.put(offer.offer_id)
        self.permits.acquire()
        return Decision.for_offer(offer, True, "gated")

    def _interrupt(self) -> None:
        self.permits.release()


def test_drop_oldest_reports_the_dropped_offer():
    judge = GatedJudge(max_pending=2, on_full="drop_oldest")
    judge.offer([offer([1.0], 0.0, offer_id=0)])
    assert judge.started.get(timeout=2) == 0  # offer 0 is being judged; it is not counted as waiting
    judge.offer([offer([1.0], 0.0, offer_id=i) for i in (1, 2, 3)])  # 3 does not fit: 1 is dropped
    assert judge.pending() == 4
    assert judge.poll() == [Decision(1, 0, "leader_0", "leader", None, "dropped")]
    for _ in range(3):
        judge.permits.release()
    decisions = collect(judge, 3)
    assert [(d.offer_id, d.accepted, d.source) for d in decisions] == [
        (0, True, "gated"),
        (2, True, "gated"),
        (3, True, "gated"),
    ]
    assert judge.pending() == 0
    judge.close()


def test_wait_blocks_offer_until_there_is_room():
    judge = GatedJudge(max_pending=1, on_full="wait")
    judge.offer([offer([1.0], 0.0, offer_id=0)])
    assert judge.started.get(timeout=2) == 0
    judge.offer([offer([1.0], 0.0, offer_id=1)])  # fills the queue
    blocked = threading.Thread(target=judge.offer, args=([offer([1.0], 0.0, offer_id=2)],))
    blocked.start()
    blocked.join(timeout=0.2)
    assert blocked.is_alive()  # no room: offer() waits
    judge.permits.release()  # 0 is decided, the worker takes 1, offer 2 fits
    blocked.join(timeout=2)
    assert not blocked.is_alive()
    assert judge.started.get(timeout=2) == 1
    judge.permits.release()
    judge.permits.release()
    assert [d.offer_id for d in collect(judge, 3)] == [0, 1, 2]
    judge.close()


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_stop_request_ends_the_wait_for_room(sig: str):
    """on_full=wait blocks offer() in the main thread; Ctrl-C or SIGTERM there must end the wait (the offer
    goes in over the limit) so that the training loop can checkpoint and exit as it does otherwise."""
    judge = GatedJudge(max_pending=1, on_full="wait")
    judge.offer([offer([1.0], 0.0, offer_id=0)])
    assert judge.started.get(timeout=2) == 0
    judge.offer([offer([1.0], 0.0, offer_id=1)])  # fills the queue
    signum = getattr(signal, sig)
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signum))
    with StopOnSignals() as stop:
        timer.start()
        t0 = time.monotonic()
        judge.offer([offer([1.0], 0.0, offer_id=2)])  # no room, and nobody answers: only the signal ends it
        waited = time.monotonic() - t0
        assert interrupt.requested() == sig and stop.exit_code == 128 + signum
    timer.join()
    assert 0.25 < waited < 3.0 and judge.pending() == 3  # 0 on screen, 1 and 2 waiting
    judge.close()
    assert [(d.offer_id, d.source) for d in judge.poll()] == [(0, "gated"), (1, "closed"), (2, "closed")]


def test_close_reports_waiting_offers():
    judge = GatedJudge(max_pending=4, on_full="drop_oldest")
    judge.offer([offer([1.0], 0.0, offer_id=i) for i in range(3)])
    assert judge.started.get(timeout=2) == 0
    judge.close()  # the interrupt lets offer 0 finish; 1 and 2 were never shown
    assert [(d.offer_id, d.source) for d in judge.poll()] == [(0, "gated"), (1, "closed"), (2, "closed")]
    with pytest.raises(RuntimeError, match="closed"):
        judge.offer([offer([1.0], 0.0, offer_id=9)])


def test_queue_arguments_are_validated():
    with pytest.raises(ValueError, match=r"on_full must be one of \['pace', 'drop_oldest', 'wait'\]"):
        GatedJudge(on_full="block")
    with pytest.raises(ValueError, match="max_pending must be a positive int"):
        GatedJudge(max_pending=0)


# ------------------------------------------------------------------------------------------ decision log


def test_decision_log_round_trip(tmp_path):
    path = tmp_path / "logs" / "decisions.jsonl"
    judge = SimulatedJudge(decision_log=path)
    judge.offer([offer([6.0], 5.0, offer_id=0), offer([1.0], 5.0, offer_id=1)])
    assert not path.exists() or path.read_text() == ""  # nothing is durable before poll
    returned = judge.poll()
    assert DecisionLog(path).read() == returned
    judge.offer([offer([1.0], 5.0, success=False, offer_id=2)])
    returned += judge.poll()
    assert DecisionLog(path).read() == returned
    assert [d.accepted for d in returned] == [True, False, False]


def test_decision_log_torn_last_line(tmp_path):
    path = tmp_path / "d.jsonl"
    log = DecisionLog(path)
    good = [
        Decision(0, 0, "leader_0", "leader", True, "console"),
        Decision(1, 0, "follower_0", "follower", None, "timeout"),
    ]
    log.append(good)
    with path.open("a") as f:
        f.write('{"offer_id": 2, "episode": 1, "ag')  # the process died mid-write
    with pytest.warns(UserWarning, match="torn last line 3"):
        assert log.read() == good
    with pytest.warns(UserWarning, match="removing a torn last line"):
        reopened = DecisionLog(path)
    later = Decision(2, 1, "leader_0", "leader", False, "console")
    reopened.append([later])
    assert reopened.read() == [*good, later]


def test_decision_log_complete_last_line_without_newline_is_kept(tmp_path):
    path = tmp_path / "d.jsonl"
    path.write_text(
        '{"offer_id": 0, "episode": 0, "agent": "a", "group": "leader", "accepted": true, "source": "x"}'
    )
    assert DecisionLog(path).read() == [Decision(0, 0, "a", "leader", True, "x")]
    DecisionLog(path).append([Decision(1, 0, "a", "leader", None, "x")])
    assert [d.offer_id for d in DecisionLog(path).read()] == [0, 1]


def test_decision_log_bad_middle_line_raises(tmp_path):
    path = tmp_path / "d.jsonl"
    DecisionLog(path).append([Decision(0, 0, "a", "leader", True, "x")])
    with path.open("a") as f:
        f.write("garbage\n")
    DecisionLog(path).append([Decision(1, 0, "a", "leader", True, "x")])
    with pytest.raises(ValueError, match=r"d\.jsonl line 2: not valid JSON"):
        DecisionLog(path).read()
    other = tmp_path / "e.jsonl"
    other.write_text('{"offer_id": 0}\n')
    with pytest.raises(ValueError, match=r"e\.jsonl line 1: expected an object with keys"):
        DecisionLog(other).read()


# ------------------------------------------------------------------------------------------ queued judges


def test_dropped_and_closed_offers_are_logged_too(tmp_path):
    path = tmp_path / "decisions.jsonl"
    judge = GatedJudge(max_pending=1, on_full="drop_oldest", decision_log=path)
    judge.offer([offer([1.0], 0.0, offer_id=0)])
    assert judge.started.get(timeout=2) == 0
    judge.offer([offer([1.0], 0.0, offer_id=i) for i in (1, 2)])  # 1 is dropped for 2
    assert [(d.offer_id, d.source) for d in DecisionLog(path).read()] == [(1, "dropped")]
    judge.close()  # 0 finishes on the interrupt, 2 was never shown
    assert [(d.offer_id, d.source) for d in DecisionLog(path).read()] == [
        (1, "dropped"),
        (0, "gated"),
        (2, "closed"),
    ]
    assert [d.offer_id for d in judge.poll()] == [1, 0, 2]
    assert len(DecisionLog(path).read()) == 3


# ------------------------------------------------------------------------------------------ registry, configs


def test_make_judge_names_and_arguments():
    assert isinstance(make_judge("simulated", epsilon=0.1), SimulatedJudge)
    with pytest.raises(
        ValueError,
        match=r"trainer name 'oracle' is unknown; allowed: \['browser', 'console', 'simulated'\]",
    ):
        make_judge("oracle")
    with pytest.raises(
        ValueError, match=r"^unknown key trainer.temperature \(trainer has beta, decision_log, epsilon, gamma"
    ):
        make_judge("simulated", temperature=1.0)
    with pytest.raises(ValueError, match=r"^unknown key trainer.epsilom \(close matches: epsilon\)$"):
        make_judge("simulated", epsilom=0.1)


@pytest.mark.parametrize("name", sorted(JUDGES))
def test_trainer_configs_match_constructors(name):
    cfg = yaml.safe_load((CONF / f"{name}.yaml").read_text())
    assert cfg["name"] == name
    params = inspect.signature(JUDGES[name].__init__).parameters
    policy, cfg = split_trainer_config(cfg)  # the offer desk's keys
    assert policy == AskPolicy()  # the paper's setting by default: every successful episode asked
    for key, value in cfg.items():
        if key != "name":
            assert params[key].default == value, key
    configurable = {p for p in params if p not in ("self", "input_stream", "output_stream")}
    assert set(cfg) - {"name"} == configurable
    judge = make_judge(**cfg, **({"input_stream": io.StringIO("")} if name == "console" else {}))
    judge.close()


def small_store() -> DemoStore:
    """Leader demonstrations of return 3.0 (rewards 1, 2), follower ones of 0.5."""
    metadata = {
        "task": "task1",
        "expert": "suboptimal",
        "obs_dims": {"leader": 6, "follower": 8},
        "n_actions": 5,
        "format_version": 1,
        "num_episodes": 1,
        "created": "now",
    }

    def rows(group: str, dim: int, traj_id: int, rewards: list[float]) -> TensorDict:
        n = len(rewards)
        return TensorDict(
            {
                "observation": torch.zeros(n, dim),
                "action": torch.zeros(n, dtype=torch.long),
                "eval_reward": torch.tensor(rewards),
                "episode": torch.full((n,), traj_id),
                "step": torch.arange(n),
            },
            batch_size=[n],
        )

    return DemoStore(
        {"leader": rows("leader", 6, 0, [1.0, 2.0]), "follower": rows("follower", 8, 1, [0.5])},
        {"leader": {0: 3.0}, "follower": {1: 0.5}},
        metadata,
    )


def test_make_offers_reads_current_demonstrations():
    store = small_store()
    episode = Episode(
        7,
        "task1",
        "success",
        True,
        {"leader_0": trajectory([4.0]), "follower_0": trajectory([1.0], "follower_0")},
    )
    offers = make_offers(episode, store, first_offer_id=20, plot_path="p.png")
    assert [(o.offer_id, o.agent, o.group, o.demo_return) for o in offers] == [
        (20, "leader_0", "leader", 3.0),
        (21, "follower_0", "follower", 0.5),
    ]
    assert [a.tolist() for a in offers[0].demo_eval_rewards] == [[1.0, 2.0]]
    assert offers[1].episode == 7 and offers[1].plot_path == "p.png" and offers[1].success


# ------------------------------------------------------------------------------------ log truncation, desk


def decision(offer_id: int, accepted: bool | None = True) -> Decision:
    return Decision(offer_id, offer_id // 2, "leader_0", "leader", accepted, "console")


def test_decision_log_truncate_keeps_earlier_offers_atomically(tmp_path, monkeypatch):
    log = DecisionLog(tmp_path / "decisions.jsonl")
    log.append([decision(i, i % 2 == 0) for i in (0, 1, 4, 2, 5, 3)])  # write order is not id order
    log.truncate(keep_below_offer_id=3)
    assert [(d.offer_id, d.accepted) for d in log.read()] == [(0, True), (1, False), (2, True)]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["decisions.jsonl"]  # no temp file left
    log.append([decision(3, None)])  # appends stay valid after a truncation
    assert [d.offer_id for d in DecisionLog(log.path).read()] == [0, 1, 2, 3]
    log.truncate(keep_below_offer_id=100)
    assert [d.offer_id for d in log.read()] == [0, 1, 2, 3]

    before = log.path.read_bytes()

    def crash(src, dst):
        raise OSError("power cut")

    monkeypatch.setattr("magaisil.judges.records.os.replace", crash)
    with pytest.raises(OSError, match="power cut"):
        log.truncate(keep_below_offer_id=1)
    assert log.path.read_bytes() == before  # a crash mid-truncation leaves the old log whole
    monkeypatch.undo()
    log.truncate(keep_below_offer_id=0)
    assert log.read() == [] and log.path.read_text() == ""


class ScriptedJudge(Judge):
    """A person stand-in: records what it is shown; the test answers with :meth:`answer`."""

    def __init__(self, decision_log=None) -> None:
        super().__init__(decision_log=decision_log)
        self.shown: list[Offer] = []

    def offer(self, offers: list[Offer]) -> None:
        self.shown += offers

    def answer(self, offer_id: int, accepted: bool | None) -> None:
        (o,) = [o for o in self.shown if o.offer_id == offer_id]
        with self._lock:
            self._ready.append(Decision.for_offer(o, accepted, "console"))


def two_agent_episode(number: int, leader: float = 4.0, follower: float = 1.0) -> Episode:
    agents = {"leader_0": trajectory([leader]), "follower_0": trajectory([follower], "follower_0")}
    return Episode(number, "task1", "success", True, agents)


class Receiver:
    """What the algorithm's ``accept`` would get, with one fake metric per call."""

    def __init__(self) -> None:
        self.got: list[tuple[int, int, str]] = []

    def __call__(self, offer: Offer, agent_index: int) -> dict[str, float]:
        self.got.append((offer.offer_id, agent_index, offer.agent))
        return {f"pool/fill_{offer.group}": float(len(self.got))}


def test_desk_offers_each_agent_and_hands_back_only_accepted(tmp_path):
    judge = ScriptedJudge(decision_log=tmp_path / "decisions.jsonl")
    plotted: list[int] = []

    def plot(ep: Episode) -> Path:
        plotted.append(ep.episode)
        return tmp_path / f"episode_{ep.episode}.png"

    desk, receive = OfferDesk(judge, small_store(), plot=plot), Receiver()
    assert desk.exchange([two_agent_episode(5), two_agent_episode(6)], receive) == {}
    assert [(o.offer_id, o.episode, o.agent, o.demo_return) for o in judge.shown] == [
        (0, 5, "leader_0", 3.0),
        (1, 5, "follower_0", 0.5),
        (2, 6, "leader_0", 3.0),
        (3, 6, "follower_0", 0.5),
    ]
    assert plotted == [5, 6] and judge.shown[2].plot_path == str(tmp_path / "episode_6.png")
    judge.answer(1, True)
    judge.answer(0, False)
    judge.answer(2, None)
    assert desk.exchange([], receive) == {"pool/fill_follower": 1.0}
    assert receive.got == [(1, 1, "follower_0")]  # the follower is agent 1 of its episode
    assert desk.metrics() == {
        "judge/accepted": 1.0,
        "judge/acceptance_rate": 0.5,
        "judge/answered": 3.0,
        "judge/pending": 1.0,
        "judge/dropped": 0.0,
        "judge/timeout": 0.0,
        "judge/asked": 4.0,
        "judge/rejected_unseen": 0.0,
        "judge/not_asked": 0.0,
    }
    judge.answer(2, True)  # a second answer to a settled offer changes nothing
    desk.exchange([], receive)
    assert receive.got == [(1, 1, "follower_0")] and desk.decided == 2
    assert [d.offer_id for d in DecisionLog(tmp_path / "decisions.jsonl").read()] == [1, 0, 2, 2]


def test_desk_draws_no_plot_for_a_judge_that_does_not_look():
    def plot(ep: Episode) -> Path:
        raise AssertionError("the simulated judge reads returns, not plots")

    judge = SimulatedJudge()
    desk, receive = OfferDesk(judge, small_store(), plot=plot), Receiver()
    metrics = desk.exchange([two_agent_episode(0, leader=4.0, follower=0.1)], receive)
    assert receive.got == [(0, 0, "leader_0")] and metrics == {"pool/fill_leader": 1.0}  # 4 > 3, 0.1 < 0.5
    metrics = desk.metrics()
    assert (metrics["judge/accepted"], metrics["judge/acceptance_rate"], metrics["judge/pending"]) == (
        1,
        0.5,
        0,
    )
    assert (metrics["judge/answered"], metrics["judge/asked"]) == (2.0, 2.0)


def test_desk_resume_replays_the_log_and_never_offers_a_decided_offer_twice(tmp_path):
    log = tmp_path / "decisions.jsonl"
    first = ScriptedJudge(decision_log=log)
    desk = OfferDesk(first, small_store())
    desk.exchange([two_agent_episode(0), two_agent_episode(1)], Receiver())  # offers 0-3, all pending
    checkpoint = copy.deepcopy(desk.state_dict())
    first.answer(0, True)  # pending at the checkpoint, answered after it
    first.answer(1, False)
    desk.exchange([two_agent_episode(2)], Receiver())  # offers 4, 5: made after the checkpoint
    first.answer(4, True)
    desk.exchange([], Receiver())  # the crash comes after this; only the log survives

    second = ScriptedJudge(decision_log=log)
    resumed, receive = OfferDesk(second, small_store()), Receiver()
    resumed.load_state_dict(checkpoint)
    resumed.resume()
    assert receive.got == []  # settled where the uninterrupted run settled it: at the next poll
    assert [o.offer_id for o in second.shown] == [2, 3]  # shown again at once; 0 and 1 are decided
    resumed.exchange([two_agent_episode(2)], receive)  # the resumed run regenerates episode 2
    assert receive.got == [(0, 0, "leader_0"), (4, 0, "leader_0")]
    assert [o.offer_id for o in second.shown] == [2, 3, 5]  # offer 4 was answered before the crash
    assert (resumed.accepted, resumed.decided, sorted(resumed.pending)) == (2, 3, [2, 3, 5])
    assert [d.offer_id for d in DecisionLog(log).read()] == [0, 1, 4]  # nothing logged twice


def test_desk_resume_cuts_the_log_for_a_judge_that_re_decides(tmp_path):
    log = tmp_path / "decisions.jsonl"
    episodes = [two_agent_episode(0, 3.2, 0.6), two_agent_episode(1, 3.1, 0.4)]
    desk = OfferDesk(SimulatedJudge(beta=2.0, seed=3, decision_log=log), small_store())
    desk.exchange(episodes[:1], Receiver())
    checkpoint = copy.deepcopy(desk.state_dict())
    desk.exchange(episodes[1:], Receiver())
    uninterrupted = log.read_text()
    assert [d.offer_id for d in DecisionLog(log).read()] == [0, 1, 2, 3]

    resumed = OfferDesk(SimulatedJudge(beta=2.0, seed=3, decision_log=log), small_store())
    resumed.load_state_dict(checkpoint)
    resumed.resume()
    assert [d.offer_id for d in DecisionLog(log).read()] == [0, 1]
    resumed.exchange(episodes[1:], Receiver())
    assert log.read_text() == uninterrupted  # re-decided from the checkpointed generator: the same answers
