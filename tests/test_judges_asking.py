"""What the trainer is asked: failed episodes unseen, the query budget, its selectors, the shown/answered
times of the decision log (magaisil/judges/asking.py, desk.py, base.py)."""

import copy
import io
import json
from pathlib import Path

import numpy as np
import pytest
from test_judges import Receiver, ScriptedJudge, small_store, trajectory
from test_judges_console import FeedStream, wait_for

from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.judges import ConsoleJudge, DecisionLog, SimulatedJudge
from magaisil.judges.asking import AskPolicy, allowance, choose, score_for, split_trainer_config
from magaisil.judges.base import Decision
from magaisil.judges.desk import OfferDesk
from magaisil.judges.pace import Pace
from magaisil.train import CONF_DIR

DEMOS = Path(CONF_DIR).parent / "datasets" / "task1_suboptimal.pt"


def agent(name: str, marker: float, reward: float = 4.0, steps: int = 3) -> AgentTrajectory:
    """A trajectory whose observations all equal ``marker`` (what a test score reads)."""
    traj = trajectory([reward] * steps, name)
    traj.observations = np.full((steps, 6), marker, np.float32)
    return traj


def episode(number: int, success: bool = True, marker: float = 0.0) -> Episode:
    agents = {"leader_0": agent("leader_0", marker), "follower_0": agent("follower_0", -marker)}
    return Episode(number, "task1", "success" if success else "leader_wall", success, agents)


def mean_obs(traj: AgentTrajectory) -> float:
    """A stand-in discriminator: reads observations only."""
    return float(np.mean(traj.observations))


# ------------------------------------------------------------------------------------- failed episodes


def test_failed_episodes_are_rejected_unseen_by_default(tmp_path):
    judge = ScriptedJudge(decision_log=tmp_path / "decisions.jsonl")
    desk = OfferDesk(judge, small_store())
    desk.exchange([episode(0, success=False), episode(1)], Receiver())
    assert [o.offer_id for o in judge.shown] == [2, 3]  # episode 0 crashed: never shown
    counts = desk.counts()
    assert (counts["rejected_unseen"], counts["asked"], counts["pending"]) == (2, 2, 2)
    assert desk.decided == 2 and desk.accepted == 0  # rejections, as the simulated trainer answers
    logged = DecisionLog(tmp_path / "decisions.jsonl").read()
    assert [(d.offer_id, d.accepted, d.source) for d in logged] == [
        (0, False, "unseen"),
        (1, False, "unseen"),
    ]


def test_a_person_is_told_once_when_the_first_episodes_all_fail():
    """A short run whose every episode fails asks nothing: the console says so in one line, with the count
    so far, once; the first question ends that silence and nothing more is said about it."""
    out = io.StringIO()
    judge = ConsoleJudge(timeout_s=60.0, input_stream=FeedStream(), output_stream=out)
    desk = OfferDesk(judge, small_store())
    desk.exchange([], Receiver())  # a batch that finished no episode says nothing
    assert out.getvalue() == ""
    desk.exchange(
        [episode(0, success=False), episode(1, success=False), episode(2, success=False)], Receiver()
    )
    line = (
        "[trainer] the first 3 episodes all failed; a failed episode is rejected without being shown, so "
        "nothing has been asked yet (trainer.offer_failed=true shows them too)\n"
    )
    assert out.getvalue() == line
    desk.exchange([episode(3, success=False), episode(4, success=False)], Receiver())
    assert out.getvalue() == line  # not again while nothing changes
    desk.exchange([episode(5)], Receiver())  # a question: the silence is over
    wait_for(lambda: "accept leader_0 of episode 5?" in out.getvalue())
    desk.exchange([episode(6, success=False)], Receiver())
    judge.close()
    assert out.getvalue().count("all failed") == 1 and desk.counts()["rejected_unseen"] == 12


@pytest.mark.parametrize("first_succeeds", [True, False])
def test_nothing_is_said_when_something_is_asked_or_nobody_reads(first_succeeds: bool, capsys):
    said: list[str] = []
    judge = ScriptedJudge()
    judge.notice = said.append
    desk = OfferDesk(judge, small_store())
    desk.exchange([episode(0, success=first_succeeds), episode(1, success=True)], Receiver())
    assert said == []  # something was asked in the first batch
    simulated = OfferDesk(SimulatedJudge(), small_store())
    simulated.exchange([episode(0, success=False)], Receiver())
    assert simulated.counts()["rejected_unseen"] == 2
    assert capsys.readouterr() == ("", "")  # the simulated trainer prints nothing


def test_failed_episodes_are_offered_with_the_option():
    judge = ScriptedJudge()
    desk = OfferDesk(judge, small_store(), policy=AskPolicy(offer_failed=True))
    desk.exchange([episode(0, success=False), episode(1)], Receiver())
    assert [o.offer_id for o in judge.shown] == [0, 1, 2, 3]
    assert desk.counts()["rejected_unseen"] == 0


def test_simulated_trainer_answers_failed_episodes_the_same_either_way():
    episodes = [episode(i, success=i % 3 != 0) for i in range(9)]
    results = []
    for offer_failed in (False, True):
        desk = OfferDesk(SimulatedJudge(beta=0.5, seed=1), small_store(), policy=AskPolicy(offer_failed))
        receive = Receiver()
        desk.exchange(episodes, receive)
        results.append((receive.got, desk.accepted, desk.decided, desk.judge._rng.random()))
    assert results[0] == results[1]  # same accepted trajectories, same generator state afterwards


# ------------------------------------------------------------------------------------------------ budget


def test_allowance_accrues_evenly_and_is_capped_per_run():
    per_run = AskPolicy(budget=10)
    assert [allowance(per_run, 100, e, 0) for e in (0, 9, 10, 55, 100, 130)] == [0, 0, 1, 5, 10, 10]
    assert allowance(per_run, 100, 100, 7) == 3
    window = AskPolicy(budget=2, budget_every=10)
    assert [allowance(window, 100, e, 0) for e in (4, 5, 10, 130)] == [0, 1, 2, 26]
    assert allowance(AskPolicy(), 100, 50, 0) is None


@pytest.mark.parametrize("selector", ["all", "random", "discriminator"])
@pytest.mark.parametrize("budget", [1, 7, 50])
def test_a_budget_of_k_yields_exactly_k_offers(selector, budget):
    judge = ScriptedJudge()
    score = mean_obs if selector == "discriminator" else None
    policy = AskPolicy(budget=budget, selector=selector)
    desk = OfferDesk(judge, small_store(), policy=policy, score=score, run_episodes=60)
    for start in range(0, 60, 4):  # batches of four episodes, two agents each: 120 candidates
        desk.exchange([episode(i, marker=float(i % 5)) for i in range(start, start + 4)], Receiver())
    assert len(judge.shown) == budget == desk.counts()["asked"]
    assert len({o.offer_id for o in judge.shown}) == budget
    assert desk.counts()["not_asked"] + len(desk.shortlist) == 120 - budget


def test_budget_per_episodes_window():
    judge = ScriptedJudge()
    desk = OfferDesk(judge, small_store(), policy=AskPolicy(budget=1, budget_every=5), run_episodes=1000)
    for i in range(20):
        desk.exchange([episode(i)], Receiver())
    assert [o.episode for o in judge.shown] == [
        0,
        5,
        10,
        15,
    ]  # one per five episodes: the first of each window


def test_discriminator_selector_never_reads_the_evaluation_reward():
    rng = np.random.default_rng(0)
    batches = [[episode(4 * b + i, marker=float(rng.normal())) for i in range(4)] for b in range(10)]

    def chosen(garbage: bool) -> list[int]:
        judge = ScriptedJudge()
        policy = AskPolicy(budget=8, selector="discriminator")
        desk = OfferDesk(judge, small_store(), policy=policy, score=mean_obs, run_episodes=40)
        for batch in copy.deepcopy(batches):
            for ep in batch:
                for traj in ep.agents.values():
                    if garbage:
                        traj.eval_rewards = rng.normal(0, 1e6, traj.length).astype(np.float32)
            desk.exchange(batch, Receiver())
        return [o.offer_id for o in judge.shown]

    first = chosen(False)
    assert len(first) == 8 and chosen(True) == first


def test_discriminator_selector_picks_the_most_expert_like_within_each_group():
    trajs = [
        agent("leader_0", 1.0),
        agent("leader_0", 3.0),
        agent("follower_0", -9.0),
        agent("follower_0", -5.0),
    ]
    # the follower scores far below the leader, yet its best trajectory ranks with the leader's best
    assert choose(trajs, 2, "discriminator", np.random.default_rng(0), mean_obs) == [1, 3]
    assert choose(trajs, 2, "all", np.random.default_rng(0)) == [0, 1]
    assert len(choose(trajs, 3, "random", np.random.default_rng(0))) == 3
    assert choose(trajs, 9, "random", np.random.default_rng(0)) == [0, 1, 2, 3]


def test_budgeted_desk_resumes_from_its_checkpoint(tmp_path):
    episodes = [episode(i, marker=float(i % 3)) for i in range(12)]
    policy = AskPolicy(budget=4, selector="random")

    def desk_for(log) -> OfferDesk:
        return OfferDesk(
            SimulatedJudge(seed=2, decision_log=log), small_store(), policy=policy, run_episodes=12
        )

    whole = desk_for(tmp_path / "a.jsonl")
    for i in range(0, 12, 2):
        whole.exchange(episodes[i : i + 2], Receiver())
    first = desk_for(tmp_path / "b.jsonl")
    for i in range(0, 6, 2):
        first.exchange(episodes[i : i + 2], Receiver())
    state = copy.deepcopy(first.state_dict())
    first.exchange(episodes[6:8], Receiver())  # lost in the crash
    resumed = desk_for(tmp_path / "b.jsonl")
    resumed.load_state_dict(state)
    resumed.resume()
    for i in range(6, 12, 2):
        resumed.exchange(episodes[i : i + 2], Receiver())
    assert (tmp_path / "a.jsonl").read_text() == (tmp_path / "b.jsonl").read_text()
    assert resumed.counts() == whole.counts() and whole.counts()["asked"] == 4


# ------------------------------------------------------------------------------------------ configuration


def test_policy_errors_name_the_field_and_the_allowed_values():
    with pytest.raises(
        ValueError, match=r"trainer.selector must be one of \['all', 'random', 'discriminator'\]"
    ):
        AskPolicy(budget=5, selector="smart")
    with pytest.raises(ValueError, match=r"trainer.budget must be null or an int >= 1, got 0"):
        AskPolicy(budget=0)
    with pytest.raises(ValueError, match=r"trainer.selector=random needs trainer.budget"):
        AskPolicy(selector="random")
    with pytest.raises(ValueError, match=r"trainer.budget_every needs trainer.budget"):
        AskPolicy(budget_every=5)
    policy, rest = split_trainer_config(
        {"name": "simulated", "epsilon": 0.1, "budget": 3, "selector": "random"}
    )
    assert policy == AskPolicy(budget=3, selector="random") and rest == {"name": "simulated", "epsilon": 0.1}


def test_discriminator_selector_needs_an_algorithm_with_a_discriminator():
    class NoDiscriminator:
        name = "filtered_bc"

    class WithDiscriminator:
        def expert_likeness(self, traj, slot):
            return float(slot)

    policy = AskPolicy(budget=5, selector="discriminator")
    with pytest.raises(ValueError, match=r"algo 'filtered_bc' has none \(use selector=random or all\)"):
        score_for(policy, NoDiscriminator(), None)
    assert score_for(policy, WithDiscriminator(), 3)(None) == 3.0  # the slot goes to the algorithm
    assert score_for(AskPolicy(budget=5, selector="random"), NoDiscriminator(), None) is None


# ---------------------------------------------------------------------------------------- the decision log


def test_old_logs_without_times_still_read(tmp_path):
    path = tmp_path / "decisions.jsonl"
    old = {
        "offer_id": 0,
        "episode": 0,
        "agent": "leader_0",
        "group": "leader",
        "accepted": True,
        "source": "console",
    }
    path.write_text(json.dumps(old) + "\n")
    (d,) = DecisionLog(path).read()
    assert (d.accepted, d.shown_at, d.answered_at) == (True, None, None)
    DecisionLog(path).append([Decision(1, 0, "follower_0", "follower", False, "browser", 10.0, 12.5)])
    assert [(d.shown_at, d.answered_at) for d in DecisionLog(path).read()] == [(None, None), (10.0, 12.5)]


def test_pace_counts():
    pace = Pace()
    sources = ["console", "browser", "dropped", "dropped", "timeout", "unseen", "not_asked", "closed"]
    pace.add([Decision(i, 0, "leader_0", "leader", None, s) for i, s in enumerate(sources)])
    assert pace.counts(pending=3) == {"answered": 2, "pending": 3, "dropped": 2, "timeout": 1}
    assert pace.text(3) == "2 answered, 3 pending, 2 dropped, 1 timed out"


# ------------------------------------------------------------------------------ the workload study's rows


def test_workload_rows_compose_into_valid_policies():
    import yaml
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    experiment = yaml.safe_load((Path(CONF_DIR) / "experiment" / "workload.yaml").read_text())
    combos = experiment["hydra"]["sweeper"]["params"]["+combo"].split(",")
    seen = set()
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        for combo in [*combos, "magaisil_suboptimal_person"]:
            cfg = compose("train", overrides=[f"+combo={combo}"])
            policy, judge_args = split_trainer_config(OmegaConf.to_container(cfg.trainer, resolve=True))
            noise = (judge_args.get("epsilon", 0.0), judge_args.get("beta"))
            seen.add((judge_args["name"], policy.budget, policy.selector, noise))
    rational = {(b, s) for name, b, s, noise in seen if name == "simulated" and noise == (0.0, None)}
    assert rational == {(None, "all")} | {(b, s) for b in (50, 150, 500) for s in ("random", "discriminator")}
    assert ("simulated", 150, "discriminator", (0.1, None)) in seen
    assert ("simulated", 150, "discriminator", (0.0, 0.1)) in seen
    assert ("browser", 150, "discriminator", (0.0, None)) in seen  # the person's session (no noise keys)


def test_real_discriminator_score_reads_observations_and_actions_only():
    """MAGAIL.expert_likeness: the mean logit of the group's own discriminator, blind to eval rewards."""
    import torch
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf
    from tensordict import TensorDict

    from magaisil.algorithms.gail import MAGAISIL
    from magaisil.data.demos import DemoStore
    from magaisil.envs.config import env_config
    from magaisil.envs.geometry import load_task
    from magaisil.envs.torchrl_env import FormationEnv

    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("train", overrides=["num_envs=2", "algo=magaisil"])
    env = FormationEnv(
        load_task("task1"), env_config(OmegaConf.to_container(cfg.env, resolve=True)), num_envs=2
    )
    store = DemoStore.load(DEMOS, device="cpu")
    algo = MAGAISIL([cfg], env, [store], torch.device("cpu"))
    rng = np.random.default_rng(0)
    traj = agent("follower_0", 0.0, steps=12)
    traj.observations = rng.normal(size=(12, 8)).astype(np.float32)
    traj.actions = rng.integers(0, 5, 12)
    disc = algo.discriminators["follower"]
    td = TensorDict(
        {
            ("follower", "observation"): torch.as_tensor(traj.observations),
            ("follower", "action"): torch.as_tensor(traj.actions),
        },
        batch_size=[12],
    )
    expected = float(disc(td).get(("follower", "logit")).mean())
    (slot,) = algo.slots
    assert algo.expert_likeness(traj, slot) == pytest.approx(expected, abs=1e-6)
    before = algo.expert_likeness(traj, slot)
    traj.eval_rewards = rng.normal(0, 1e6, 12).astype(np.float32)
    assert algo.expert_likeness(traj, slot) == before
    score = score_for(AskPolicy(budget=3, selector="discriminator"), algo, slot)
    assert score(traj) == before  # the first seed's discriminator (a solo run's only one)
