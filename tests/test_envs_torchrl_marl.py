"""torchrl's own multi-agent PPO pieces on the env with their MARL keys and no remapping: a collector with a
per-group policy, GAE and a ClipPPOLoss per group (MAPPO: centralised critic), as in torchrl's MARL
tutorials, over :func:`eval_reward_as_reward`'s ``(group, "reward")`` and the env's per-group flags."""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch.distributions import Categorical
from torchrl.collectors import Collector
from torchrl.envs.utils import check_env_specs
from torchrl.modules import MultiAgentMLP, ProbabilisticActor
from torchrl.objectives import ClipPPOLoss

from magaisil import make_env
from magaisil.envs.torchrl_env import eval_reward_as_reward


def mappo(env, group: str) -> tuple[ProbabilisticActor, ClipPPOLoss]:
    """The tutorial's MAPPO for one group: decentralised actor, centralised critic, torchrl's key names."""
    n, dim = len(env.group_map[group]), env.observation_spec[group, "observation"].shape[-1]
    net = MultiAgentMLP(dim, 5, n_agents=n, centralised=False, share_params=True, depth=1, num_cells=16)
    actor = ProbabilisticActor(
        TensorDictModule(net, in_keys=[(group, "observation")], out_keys=[(group, "logits")]),
        in_keys=[(group, "logits")],
        out_keys=[(group, "action")],
        distribution_class=Categorical,
        return_log_prob=True,
        spec=env.full_action_spec[group, "action"],
    )
    value = MultiAgentMLP(dim, 1, n_agents=n, centralised=True, share_params=True, depth=1, num_cells=16)
    critic = TensorDictModule(value, in_keys=[(group, "observation")], out_keys=[(group, "state_value")])
    loss = ClipPPOLoss(actor, critic)
    loss.set_keys(
        reward=(group, "reward"),
        action=(group, "action"),
        sample_log_prob=(group, "action_log_prob"),
        value=(group, "state_value"),
        done=(group, "done"),
        terminated=(group, "terminated"),
        advantage=(group, "advantage"),
        value_target=(group, "value_target"),
    )
    loss.make_value_estimator(gamma=0.9, lmbda=0.95)  # torchrl.objectives.value.GAE
    return actor, loss


def test_eval_reward_as_reward_is_a_copy_with_its_spec() -> None:
    env = eval_reward_as_reward(make_env(num_envs=2, num_followers=2, seed=0))
    check_env_specs(env, seed=0)
    assert set(env.reward_keys) >= {("leader", "reward"), ("follower", "reward")}
    assert env.full_reward_spec["follower", "reward"].shape == (2, 2, 1)
    nxt = env.rand_step(env.reset())["next"]
    for group in ("leader", "follower"):
        assert torch.equal(nxt[group, "reward"], nxt[group, "eval_reward"])


def test_torchrl_gae_and_mappo_loss_run_on_the_env_without_remapping() -> None:
    torch.manual_seed(0)
    env = eval_reward_as_reward(make_env(num_envs=2, num_followers=2, seed=0, max_steps=3))
    parts = {g: mappo(env, g) for g in env.group_map}
    policy = TensorDictSequential(*(actor for actor, _ in parts.values()))
    collector = Collector(env, policy, frames_per_batch=16, total_frames=16)
    data = next(iter(collector))
    collector.shutdown()
    assert data.batch_size == (2, 8)
    done = data["next", "done"]  # [2, 8, 1]: max_steps=3 ends every env within the batch
    assert done.any()
    for group, (_, loss) in parts.items():
        n = len(env.group_map[group])
        assert torch.equal(data["next", group, "done"], done[:, :, None].expand(2, 8, n, 1))
        with torch.no_grad():
            loss.value_estimator(
                data, params=loss.critic_network_params, target_params=loss.target_critic_network_params
            )
        advantage, target = data[group, "advantage"], data[group, "value_target"]
        assert advantage.shape == (2, 8, n, 1) and torch.isfinite(advantage).all()
        # At an episode's last step GAE reads the group's flags: no lambda-tail from the next episode, and
        # a bootstrap on the step's own next state unless it terminated.
        nxt, value = data["next", group], data[group, "state_value"]
        torch.testing.assert_close(advantage, target - value)
        end = done[:, :, None].expand_as(target)  # the root's flags: what the group's must say
        alive = (~data["next", "terminated"][:, :, None]).float()
        one_step = nxt["reward"] + 0.9 * alive * nxt["state_value"]
        torch.testing.assert_close(target[end], one_step[end])
        out = loss(data)
        total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
        total.backward()
        grads = [p.grad for p in loss.parameters() if p.requires_grad]
        assert grads and all(g is not None and torch.isfinite(g).all() for g in grads)
        assert any(g.abs().sum() > 0 for g in grads)
