"""The learned judge (magaisil/judges/learned.py) and the offer desk with it (desk.py): it learns a separable
set, reads no evaluation reward, logs its decisions as "learned" with their probability, resumes exactly,
stops below its agreement floor and says so once, leaves a person's answers alone; its config fails in one
line, and the variant, the person combo and the workload_learned preset compose (features:
tests/test_judges_features.py)."""

import copy
import logging
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from magaisil.data.demos import DemoStore
from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.judges.asking import AskPolicy, split_trainer_config
from magaisil.judges.base import Judge, Offer
from magaisil.judges.desk import OfferDesk
from magaisil.judges.learned import LearnedConfig, LearnedJudge
from magaisil.judges.records import Decision, DecisionLog
from magaisil.judges.simulated import SimulatedJudge
from magaisil.train import CONF_DIR

CFG = LearnedConfig(enabled=True)


def synthetic(
    rng: np.random.Generator, good: bool, group: str = "follower", steps: int = 40
) -> AgentTrajectory:
    """A trajectory whose plotted series say how good it is: a good one keeps away from the wall (~18 m
    against ~8 m) and close to its leader; its evaluation rewards are noise, unrelated to the label."""
    wall = rng.normal(18.0 if good else 8.0, 2.0, steps).astype(np.float32)
    gap = rng.normal(10.0 if good else 16.0, 1.5, steps).astype(np.float32) if group == "follower" else None
    heading = rng.normal(0.0, 0.1 if good else 0.3, steps).astype(np.float32) if gap is not None else None
    return AgentTrajectory(
        agent=f"{group}_0",
        group=group,
        observations=rng.normal(size=(steps, 8)).astype(np.float32),
        actions=rng.integers(0, 5, steps),
        eval_rewards=rng.normal(size=steps).astype(np.float32),
        positions=np.cumsum(rng.normal(size=(steps + 1, 2)), axis=0).astype(np.float32),
        headings=rng.normal(0.0, 0.2, steps + 1).astype(np.float32),
        wall_distance=wall,
        leader_distance=gap,
        heading_deviation=heading,
    )


def labelled(n: int, seed: int, group: str = "follower") -> list[tuple[AgentTrajectory, bool]]:
    rng = np.random.default_rng(seed)
    labels = rng.random(n) < 0.5
    return [(synthetic(rng, bool(y), group), bool(y)) for y in labels]


def trained(n: int = 40, cfg: LearnedConfig = CFG, seed: int = 0) -> LearnedJudge:
    judge = LearnedJudge(cfg, seed=seed)
    for traj, y in labelled(n, seed=100 + seed):
        judge.learn(traj, y)
    return judge


def test_it_learns_a_separable_set_from_forty_answers():
    judge = trained(40)
    test = labelled(300, seed=7)
    views = [judge.assess(t) for t, _ in test]
    accuracy = np.mean([(v.probability >= 0.5) == y for v, (_, y) in zip(views, test)])
    assert accuracy >= 0.95
    decided = [(v.verdict, y) for v, (_, y) in zip(views, test) if v.verdict is not None]
    assert len(decided) >= 0.8 * len(test)  # confident on most of a well separated set
    assert np.mean([v == y for v, y in decided]) >= 0.98  # and right where it decides


def test_it_decides_nothing_before_it_has_both_kinds_of_answer():
    judge = LearnedJudge(CFG)
    rng = np.random.default_rng(3)
    for _ in range(30):
        judge.learn(synthetic(rng, True), True)  # 30 accepts, no reject
    assert not judge.decides("follower") and not judge.decides("leader")
    for _ in range(CFG.min_each):
        judge.learn(synthetic(rng, False), False)
    assert judge.decides("follower") and not judge.decides("leader")  # per group


def test_a_poisoned_evaluation_reward_changes_nothing():
    """The features never read eval_rewards: replacing them by huge, NaN or label-revealing values leaves
    every probability and verdict bit-identical."""
    data, test = labelled(40, seed=1), labelled(50, seed=2)

    def poison(traj: AgentTrajectory, y: bool) -> AgentTrajectory:
        bad = copy.deepcopy(traj)
        bad.eval_rewards = np.full_like(traj.eval_rewards, 1e9 if y else np.nan)
        return bad

    clean, poisoned = LearnedJudge(CFG), LearnedJudge(CFG)
    for traj, y in data:
        clean.learn(traj, y)
        poisoned.learn(poison(traj, y), y)
    for traj, y in test:
        a, b = clean.assess(traj), poisoned.assess(poison(traj, not y))
        assert (a.probability, a.disagreement, a.verdict) == (b.probability, b.disagreement, b.verdict)


def test_state_dict_round_trip_gives_identical_later_decisions():
    first = trained(30)
    restored = LearnedJudge(CFG, seed=99)  # another seed: everything comes from the state
    restored.load_state_dict(copy.deepcopy(first.state_dict()))
    more, test = labelled(20, seed=5), labelled(40, seed=6)
    for judge in (first, restored):
        for traj, y in more:
            judge.learn(traj, y)
            judge.draw_audit()
    assert [first.assess(t) for t, _ in test] == [restored.assess(t) for t, _ in test]
    assert first.metrics() == restored.metrics()
    assert first.rng.random() == restored.rng.random()


def test_below_the_agreement_floor_it_stops_and_says_so_once():
    cfg = LearnedConfig(enabled=True, min_audits=4, min_agreement=0.75)
    judge = trained(40, cfg)
    lines = [judge.record_audit(0.95, answer) for answer in (True, True, False)]
    assert lines == [None, None, None] and judge.decides("follower")  # 2/3, but only 3 audits
    line = judge.record_audit(0.95, False)  # 2 of 4: 50% < 75%
    assert line == (
        "[trainer] the learned judge agreed with the trainer on 2 of the latest 4 audited offers (50.0% < "
        "trainer.learned.min_agreement 75.0%): it stops deciding, and every offer the budget allows is "
        "asked again"
    )
    assert not judge.decides("follower") and judge.postfix() == {"lrn": "0!", "agr": "0.50"}
    assert judge.record_audit(0.05, True) is None  # said once
    assert judge.metrics()["judge/learned_deciding"] == 0.0
    assert judge.metrics()["judge/learned_precision"] == pytest.approx(0.5)  # 2 right of 4 guessed accepts


def test_metrics_have_no_nan_before_an_audit():
    metrics = trained(30).metrics()
    assert "judge/learned_agreement" not in metrics and "judge/learned_precision" not in metrics
    assert metrics["judge/learned_labels"] == 30.0 and metrics["judge/learned_decisions"] == 0.0


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"threshold": 1.2}, "trainer.learned.threshold must be in (0.5, 1), got 1.2"),
        ({"ensemble": 0}, "trainer.learned.ensemble must be an int >= 1, got 0"),
        ({"query": "entropy"}, "trainer.learned.query must be one of ['uncertainty', 'selector']"),
        ({"window": 10}, "trainer.learned.window must be null or >= min_labels (20), got 10"),
        ({"audit_fraction": -0.1}, "trainer.learned.audit_fraction must be in [0, 1], got -0.1"),
        ({"decide": "yes"}, "trainer.learned.decide must be true or false, got 'yes'"),
        ({"members": 3}, "trainer.learned.members"),
    ],
)
def test_config_errors_name_the_field_and_the_allowed_values(override, message):
    with pytest.raises(ValueError) as err:
        LearnedConfig.from_config({"enabled": True} | override)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_the_variant_and_the_person_combo_compose_and_the_default_has_none():
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    def policy(overrides: list[str]):
        cfg = compose("train", overrides=overrides)
        return split_trainer_config(OmegaConf.to_container(cfg.trainer, resolve=True))

    with initialize_config_dir(str(Path(CONF_DIR)), version_base="1.3"):
        default, _ = policy([])
        variant, args = policy(["+variant=learned_judge"])
        person, person_args = policy(["+combo=magaisil_suboptimal_person_learned"])
    assert default.learned is None  # the paper's setting: no learned judge
    assert variant.learned == LearnedConfig(enabled=True) and "learned" not in args
    assert (person.budget, person.selector, person_args["name"]) == (100, "discriminator", "browser")
    assert person.learned == variant.learned


# ------------------------------------------------------------------------ through the offer desk (desk.py)


def store(bar: float = 0.0) -> DemoStore:
    """Demonstrations of return ``bar`` for both groups: the rational trainer accepts what beats it."""
    meta = {"task": "task1", "expert": "suboptimal", "obs_dims": {"leader": 8, "follower": 8}, "n_actions": 5}
    meta |= {"format_version": 1, "num_episodes": 1, "created": "now"}

    def rows(traj_id: int) -> TensorDict:
        data = {"observation": torch.zeros(1, 8), "action": torch.zeros(1, dtype=torch.long)}
        data |= {
            "eval_reward": torch.tensor([bar]),
            "episode": torch.tensor([traj_id]),
            "step": torch.zeros(1, dtype=torch.long),
        }
        return TensorDict(data, batch_size=[1])

    return DemoStore(
        {"leader": rows(0), "follower": rows(1)}, {"leader": {0: bar}, "follower": {1: bar}}, meta
    )


def episodes(n: int, seed: int) -> list[tuple[Episode, dict[str, bool]]]:
    """Successful two-agent episodes whose agents are good or bad at random; a good one's evaluation reward
    sums to +4, a bad one's to -4 (what the simulated trainer reads; the learned judge reads the series)."""
    rng, out = np.random.default_rng(seed), []
    for number in range(n):
        truth = {"leader_0": bool(rng.random() < 0.5), "follower_0": bool(rng.random() < 0.5)}
        agents = {a: synthetic(rng, good, a.split("_")[0]) for a, good in truth.items()}
        for a, traj in agents.items():
            traj.eval_rewards = np.full(traj.length, 0.1 if truth[a] else -0.1, np.float32)
        out.append((Episode(number, "task1", "success", True, agents), truth))
    return out


class Observing(SimulatedJudge):
    """The simulated trainer, keeping what the desk shows it of the learned judge's decisions."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.observed: list[Decision] = []

    def observe(self, decisions: list[Decision]) -> None:
        self.observed += decisions


def run_desk(desk: OfferDesk, items: list[tuple[Episode, dict[str, bool]]]) -> list[int]:
    got: list[int] = []
    for ep, _ in items:
        desk.exchange([ep], lambda o, i: got.append(o.offer_id) or {})
    return got


def test_the_desk_logs_its_decisions_as_learned_with_their_probability(tmp_path):
    log = tmp_path / "decisions.jsonl"
    judge = Observing(decision_log=log)
    cfg = LearnedConfig(enabled=True, audit_fraction=0.2)
    desk = OfferDesk(judge, store(), policy=AskPolicy(learned=cfg))
    items = episodes(120, seed=11)
    got = run_desk(desk, items)
    truth = {2 * k + i: good for k, (_, t) in enumerate(items) for i, good in enumerate(t.values())}
    lines = DecisionLog(log).read()
    assert sorted(d.offer_id for d in lines) == list(range(240))  # one line per offer, none decided twice
    learned = [d for d in lines if d.source == "learned"]
    asked = [d for d in lines if d.source == "simulated"]
    assert len(learned) + len(asked) == 240 and len(learned) >= 120  # it decides most once it has learnt
    assert all(d.probability is not None and (d.probability >= 0.5) == d.accepted for d in learned)
    assert all(d.probability is None for d in asked) and learned == judge.observed
    assert np.mean([d.accepted == truth[d.offer_id] for d in learned]) >= 0.98
    assert sorted(got) == sorted(d.offer_id for d in lines if d.accepted)  # its accepts reach the pool too
    metrics = desk.metrics()
    assert metrics["judge/learned_decisions"] == len(learned) and metrics["judge/asked"] == len(asked)
    assert metrics["judge/learned_audited"] >= 10  # a fifth of its decisions, compared outside the budget
    assert metrics["judge/learned_agreement"] >= 0.95 and metrics["judge/learned_precision"] >= 0.95
    assert desk.postfix()["lrn"] == str(len(learned))


def test_a_resumed_desk_decides_exactly_as_the_uninterrupted_one(tmp_path):
    log = tmp_path / "decisions.jsonl"
    cfg = LearnedConfig(enabled=True, audit_fraction=0.3)
    items = episodes(70, seed=12)

    def desk() -> OfferDesk:  # a noisy trainer: its generator and the learned judge's both matter
        judge = SimulatedJudge(epsilon=0.05, seed=4, decision_log=log)
        return OfferDesk(judge, store(), policy=AskPolicy(learned=cfg), seed=2)

    first = desk()
    run_desk(first, items[:35])
    checkpoint = copy.deepcopy(first.state_dict())
    run_desk(first, items[35:])
    uninterrupted, decisions = log.read_text(), DecisionLog(log).read()
    assert {d.source for d in decisions if d.offer_id >= 70} == {"learned", "simulated"}

    resumed = desk()
    resumed.load_state_dict(checkpoint)
    resumed.resume()  # the simulated trainer re-decides: the log is cut at the checkpoint
    run_desk(resumed, items[35:])
    assert log.read_text() == uninterrupted and DecisionLog(log).read() == decisions
    a, b = first.learned, resumed.learned
    assert a.metrics() == b.metrics() and a.rng.bit_generator.state == b.rng.bit_generator.state
    for group in ("leader", "follower"):
        sa, sb = a.models[group].state_dict(), b.models[group].state_dict()
        assert all(np.array_equal(sa[k], sb[k]) for k in sa)


def test_when_the_trainer_stops_agreeing_it_stops_deciding_and_says_so_once(tmp_path, caplog):
    cfg = LearnedConfig(enabled=True, audit_fraction=1.0, min_audits=5, min_agreement=0.75)
    judge = SimulatedJudge(decision_log=tmp_path / "decisions.jsonl")
    desk = OfferDesk(judge, store(), policy=AskPolicy(learned=cfg))
    run_desk(desk, episodes(60, seed=13))
    assert desk.metrics()["judge/learned_agreement"] == 1.0
    desk.store = store(bar=100.0)  # the bar rises out of reach: the trainer now rejects every offer
    with caplog.at_level(logging.WARNING, logger="magaisil.judges.desk"):
        run_desk(desk, episodes(40, seed=14))
    stops = [r.getMessage() for r in caplog.records if "stops deciding" in r.getMessage()]
    assert len(stops) == 1 and stops[0].startswith("[trainer] the learned judge agreed with the trainer on")
    metrics = desk.metrics()
    assert metrics["judge/learned_deciding"] == 0.0 and metrics["judge/learned_agreement"] < 1.0  # whole run
    last = max(d.offer_id for d in DecisionLog(judge.decision_log.path).read() if d.source == "learned")
    assert last < 170  # nothing decided by it in the last 15 episodes: every offer back to the trainer
    assert desk.postfix()["lrn"].endswith("!")


class Person(Judge):
    """A person who answers at once, by the episode's truth, except that audited offers are rejected."""

    source = "console"

    def __init__(self, truth: dict[tuple[int, str], bool], **kwargs) -> None:
        super().__init__(**kwargs)
        self.truth, self.shown = truth, []

    def offer(self, offers: list[Offer]) -> None:
        self.shown += offers
        with self._lock:
            self._ready += [
                Decision.for_offer(o, o.audit is None and self.truth[(o.episode, o.agent)], self.source)
                for o in offers
            ]


def test_a_person_audit_is_a_question_and_the_persons_answer_is_the_one_applied(tmp_path):
    items = episodes(80, seed=15)
    truth = {(ep.episode, a): good for ep, t in items for a, good in t.items()}
    judge = Person(truth, decision_log=tmp_path / "decisions.jsonl")
    cfg = LearnedConfig(enabled=True, audit_fraction=0.25, min_audits=1000)  # never stops in this test
    desk = OfferDesk(judge, store(), policy=AskPolicy(learned=cfg))
    got = set(run_desk(desk, items))
    audited = [d for d in DecisionLog(judge.decision_log.path).read() if d.probability is not None]
    audited = [d for d in audited if d.source == "console"]
    assert len(audited) >= 5 and all(not d.accepted and d.offer_id not in got for d in audited)
    assert [o.offer_id for o in judge.shown if o.audit is not None] == [d.offer_id for d in audited]
    metrics = desk.metrics()  # it guessed accept on some of them: those count against it
    assert metrics["judge/learned_audited"] == len(audited)
    guessed = sum(d.probability >= 0.5 for d in audited)
    assert metrics["judge/learned_agreement"] == pytest.approx(1 - guessed / len(audited))


def test_the_learned_workload_preset_composes_and_each_row_is_what_its_name_says():
    """conf/experiment/workload_learned.yaml (not run here: 17 rows x 10 seeds x 1000 episodes)."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from magaisil.config import validate_app

    with initialize_config_dir(str(Path(CONF_DIR)), version_base="1.3"):
        preset = compose("train", overrides=["+experiment=workload_learned", "run_dir=outputs/x"])
        validate_app(preset)
        sweep = compose("train", ["+experiment=workload_learned"], return_hydra_config=True).hydra.sweeper
        rows = str(sweep.params["+combo"]).split(",")
        composed = {row: compose("train", overrides=[f"+combo={row}"]) for row in rows}
    assert len(rows) == 17 and rows[0] == "magaisil_suboptimal"  # unlimited first: the target rows lead
    assert (preset.episodes, list(preset.seeds)) == (1000, list(range(10)))
    labels = set()
    for row, cfg in composed.items():
        validate_app(cfg)
        policy, args = split_trainer_config(OmegaConf.to_container(cfg.trainer, resolve=True))
        labels.add(cfg.label)
        if row == "magaisil_suboptimal":  # unlimited: the paper's setting, every successful episode offered
            assert (cfg.algo.name, policy.budget, policy.learned, args.get("epsilon", 0.0)) == (
                "magaisil",
                None,
                None,
                0.0,
            )
            continue
        budget = int(row.split("budget")[1].split("_")[0])
        assert (cfg.algo.name, policy.budget, policy.selector, args["name"]) == (
            "magaisil",
            budget,
            "discriminator",
            "simulated",
        )
        assert (policy.learned is None) == ("_learned" not in row), row
        assert args.get("epsilon", 0.0) == (0.1 if "eps01" in row else 0.0), row
        assert args.get("beta") == (0.1 if "stochastic" in row else None), row
        if policy.learned is not None:
            assert policy.learned.decide == (not row.endswith("_queries")), row
            assert policy.learned.query == ("selector" if row.endswith("_pseudolabels") else "uncertainty")
    assert len(labels) == len(rows)
