"""The discriminators' wiring with real data: MAGAIL on Task I trains D on rollouts of the
untrained policy against the shipped demonstrations; afterwards D must score demonstration pairs above
rollout pairs and the relabelled reward must follow. Swapping the agent and expert samples in
``MAGAIL.update_reward_model`` (or the label convention in the loss) makes this test fail."""

from __future__ import annotations

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from tensordict import TensorDict, TensorDictBase

from magaisil.algorithms.gail import MAGAIL
from magaisil.data.demos import DemoStore, demo_paths
from magaisil.envs.config import env_config
from magaisil.envs.geometry import task_from_dict
from magaisil.envs.torchrl_env import FormationEnv
from magaisil.train import CONF_DIR

NUM_ENVS, STEPS = 4, 60


@pytest.fixture(scope="module")
def one_thread():
    """One intra-op thread, as training runs (torch_threads: 1): on a busy 2-core machine two threads make
    these small steps ~20x slower."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def trained(one_thread) -> tuple[MAGAIL, TensorDictBase, dict[str, float]]:
    """MAGAIL after 300 discriminator steps, a held-out rollout, and D's gap before training."""
    torch.manual_seed(0)
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("train", overrides=["algo=magail", "task=task1", f"num_envs={NUM_ENVS}", "seed=0"])
    task = task_from_dict(OmegaConf.to_container(cfg.task, resolve=True), "task1")
    env = FormationEnv(
        task, env_config(OmegaConf.to_container(cfg.env, resolve=True)), num_envs=NUM_ENVS, seed=0
    )
    store = DemoStore.load(demo_paths("task1", "suboptimal")[0], device="cpu")
    algo = MAGAIL([cfg], env, [store], torch.device("cpu"))
    with torch.no_grad():
        train = env.rollout(STEPS, policy=algo.policy, auto_reset=True, break_when_any_done=False)
        held_out = env.rollout(STEPS, policy=algo.policy, auto_reset=True, break_when_any_done=False)
    before = {g: gap(algo, g, held_out) for g in algo.groups}
    metrics = algo.update_reward_model(train, episodes_worth=100)[0]  # 3 steps per episode's worth: 300
    assert metrics["disc/loss_discriminator_leader"] > 0
    return algo, held_out, before


def demo_batch(algo: MAGAIL, g: str) -> TensorDict:
    """The group's demonstration pairs laid out like a rollout (every agent of the group sees the pair)."""
    data, n = algo.slots[0].store.data(g), algo.n_agents[g]
    inner = TensorDict(
        {
            "observation": data.get("observation")[:, None].expand(-1, n, -1),
            "action": data.get("action")[:, None].expand(-1, n),
        },
        batch_size=[data.shape[0], n],
    )
    return TensorDict({g: inner}, batch_size=data.shape[:1])


def scores(algo: MAGAIL, g: str, rollout: TensorDictBase) -> TensorDictBase:
    """The discriminator loss's diagnostics with all demonstration pairs against the rollout's pairs."""
    data = algo.slots[0].store.data(g)
    td = TensorDict(
        {
            "expert": {g: {"observation": data.get("observation"), "action": data.get("action")}},
            "agent": {
                g: {"observation": rollout.get((g, "observation")), "action": rollout.get((g, "action"))}
            },
        },
        batch_size=[],
    )
    with torch.no_grad():
        return algo.gail_losses[g](td)


def gap(algo: MAGAIL, g: str, rollout: TensorDictBase) -> float:
    out = scores(algo, g, rollout)
    return float(out["d_expert"] - out["d_agent"])


@pytest.mark.parametrize("group", ["leader", "follower"])
def test_discriminator_scores_demonstrations_above_rollouts(trained, group: str) -> None:
    algo, held_out, before = trained
    assert abs(before[group]) < 0.2  # untrained D does not tell them apart yet
    out = scores(algo, group, held_out)
    assert out["d_expert"].item() > 0.7 and out["d_agent"].item() < 0.3
    assert out["accuracy_expert"].item() > 0.75 and out["accuracy_agent"].item() > 0.75


@pytest.mark.parametrize("group", ["leader", "follower"])
def test_relabelled_reward_follows_the_discriminator(trained, group: str) -> None:
    algo, held_out, _ = trained
    rollout, demos = held_out.clone(), demo_batch(algo, group)
    algo.relabel(rollout)
    algo.gail_losses[group].reward(demos)
    r_rollout = rollout.get(("next", group, "reward")).flatten()
    r_demo = demos.get(("next", group, "reward")).flatten()
    assert r_rollout.shape[0] == NUM_ENVS * STEPS * algo.n_agents[group]
    assert r_demo.mean() > 2 * r_rollout.mean()
    # Most demonstration pairs earn more than most rollout pairs: the medians are ordered with a margin.
    assert r_demo.median() > r_rollout.quantile(0.75)
