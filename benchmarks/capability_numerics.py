"""Do the CPU capabilities (``ATEN_CPU_CAPABILITY=avx2`` / ``=default``) compute training's ops differently?

Every piece of a MAGAISIL update evaluated on the SAME inputs (numpy-seeded, or env states saved once), in one
fresh process per capability; ``compare`` then prints per output the share of elements that differ, the max
and mean absolute difference and the mean SIGNED difference (a bias, unlike symmetric last-bit noise), and for
discrete outputs (actions, end reasons, beam indices) how many flipped and which way::

    PY=/work/main/.venv/bin/python
    ATEN_CPU_CAPABILITY=default $PY benchmarks/capability_numerics.py states /tmp/states.pt
    ATEN_CPU_CAPABILITY=default $PY benchmarks/capability_numerics.py dump /tmp/states.pt /tmp/default.pt
    ATEN_CPU_CAPABILITY=avx2 $PY benchmarks/capability_numerics.py dump /tmp/states.pt /tmp/avx2.pt
    $PY benchmarks/capability_numerics.py compare /tmp/default.pt /tmp/avx2.pt

``states`` rolls the env with the optimal expert plus random actions and saves the poses (so both capabilities
step from identical states). ``dump`` also records, per float op, the signed error against a float64
reference computed in the same process: each capability's own bias, independent of the other's.
"""

from __future__ import annotations

import sys

import numpy as np
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives.value import GAE

from magaisil.discriminator import GroupDiscriminator
from magaisil.envs.config import env_config
from magaisil.envs.core import FormationCore
from magaisil.envs.experts import PipeExpert, load_expert_config
from magaisil.envs.geometry import load_task
from magaisil.envs.sonar import SectorCaster
from magaisil.models import ObservationNormalizer, SeededCategorical, SeedMLP
from magaisil.objectives.gail import GAILDiscriminatorLoss
from magaisil.objectives.ppo import SeedPPOLoss
from magaisil.seeding import SeedAdam, clip_grad_norm_per_seed, generators

S = 10  # seeds, as in a 10-seed batch


def f32(a: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(a, dtype=np.float32))


def make_states(path: str, envs: int = 64, steps: int = 250) -> None:
    """Poses [N, A, ...] visited by the expert with 20 % random actions (many near walls and ends)."""
    core = FormationCore(load_task("task1"), env_config(), envs)
    expert = PipeExpert(core, load_expert_config("optimal"))
    rng = np.random.default_rng(0)
    keep: dict[str, list[torch.Tensor]] = {k: [] for k in ("position", "heading", "yaw_rate", "steps")}
    obs = []  # the follower observations of those states: the networks' inputs, the same for both
    for _ in range(steps):
        for k in keep:
            keep[k].append(getattr(core, k).clone())
        obs.append(core.follower_obs.clone())
        act = expert.act()
        rand = torch.from_numpy(rng.integers(0, core.dynamics.n_actions, act.shape))
        act = torch.where(torch.from_numpy(rng.random(act.shape) < 0.2), rand, act)
        out = core.step(act)
        if out.done.any():
            core.reset(out.done)
            expert.reset(out.done)
    torch.save({"poses": {k: torch.cat(v) for k, v in keep.items()}, "follower_obs": torch.cat(obs)}, path)


def elementwise(out: dict, ref: dict) -> None:
    """Unary/binary kernels on realistic ranges; 4099 elements: vector body and scalar tail."""
    rng = np.random.default_rng(1)
    n = 4099
    x = f32(rng.normal(0, 3, n))
    p = f32(rng.uniform(1e-6, 1, n))
    y, z = f32(rng.normal(0, 20, n)), f32(rng.normal(0, 20, n))
    ops = {
        "tanh": (torch.tanh, (x,)),
        "exp": (torch.exp, (x,)),
        "log": (torch.log, (p,)),
        "sigmoid": (torch.sigmoid, (x,)),
        "softplus": (torch.nn.functional.softplus, (x,)),
        "atan2": (torch.atan2, (y, z)),
        "hypot": (torch.hypot, (y, z)),
        "sin": (torch.sin, (y,)),
        "cos": (torch.cos, (y,)),
        "remainder": (lambda a: torch.remainder(a, 2 * np.pi), (y,)),
        "log_softmax5": (lambda a: torch.log_softmax(a.reshape(-1, 5), -1), (x[:4095],)),
        "softmax5": (lambda a: torch.softmax(a.reshape(-1, 5), -1), (x[:4095],)),
        "gumbel": (lambda a: -torch.log(-torch.log(a)), (p,)),
        "sum": (lambda a: a.reshape(-1, 4099).sum(-1), (x,)),
    }
    for name, (fn, args) in ops.items():
        got = fn(*args)
        want = fn(*(a.double() for a in args))
        out[f"op/{name}"] = got
        ref[f"op/{name}"] = (got.double() - want).float()  # this capability's own signed error


def sampling(out: dict) -> None:
    """SeededCategorical on fixed logits: actions and, over many draws, each action's frequency."""
    rng = np.random.default_rng(2)
    logits = f32(rng.normal(0, 2, (S * 4000, 1, 5)))
    td = TensorDict({("g", "logits"): logits}, batch_size=[S * 4000])
    with set_exploration_type(ExplorationType.RANDOM):
        SeededCategorical("g", generators(range(S), "actions"))(td)
    out["sample/action"] = td["g", "action"]
    out["sample/log_prob"] = td["g", "action_log_prob"]
    fixed = f32(np.log([0.02, 0.08, 0.6, 0.25, 0.05])).expand(S * 20000, 1, 5).contiguous()
    td = TensorDict({("g", "logits"): fixed}, batch_size=[S * 20000])
    with set_exploration_type(ExplorationType.RANDOM):
        SeededCategorical("g", generators(range(S), "freq"))(td)
    out["sample/freq"] = torch.bincount(td["g", "action"].flatten(), minlength=5).double() / (S * 20000)


def env_step(out: dict, states: dict) -> None:
    """One step from every saved state with each of the 5 actions (the same actions for both AUVs)."""
    n = states["position"].shape[0]
    core = FormationCore(load_task("task1"), env_config(), n)
    for a in range(core.dynamics.n_actions):
        for k, v in states.items():
            setattr(core, k, v.clone())
        o = core.step(torch.full((n, core.n_agents), a))
        out[f"env{a}/leader_obs"], out[f"env{a}/follower_obs"] = o.leader_obs, o.follower_obs
        out[f"env{a}/eval_reward"], out[f"env{a}/end_reason"] = o.eval_reward, o.end_reason
        out[f"env{a}/position"], out[f"env{a}/heading"] = core.position, core.heading
        out[f"env{a}/arc"] = core.arc_length(core.position[:, 0])


def sonar_error(ref: dict, states: dict) -> None:
    """The sonar's signed error against the same caster in float64, on the saved poses (below max range)."""
    n = states["position"].shape[0]
    core = FormationCore(load_task("task1"), env_config(), n)
    pos, head = states["position"].reshape(-1, 2), states["heading"].reshape(-1)
    exact = SectorCaster(core.segments.double(), core.sonar).readings(pos.double(), head.double())
    seen = exact < core.sonar.max_range - 0.1
    got = core._cast.readings(pos, head).double()
    ref["sonar/reading_in_eps"] = ((got - exact) / (exact * torch.finfo(torch.float32).eps))[seen].float()


def learning(out: dict, obs_all: torch.Tensor) -> None:
    """Actor/critic forward, GAE, the PPO loss and its gradients, SeedAdam, the discriminator, its reward."""
    n = obs_all.shape[0] // S * S
    obs = obs_all[:n]  # [n, 1, 8] follower observations, saved once: identical inputs
    norm = ObservationNormalizer(8, S)
    for k in range(S):
        norm.fit(obs[k * (n // S) : (k + 1) * (n // S)], k)
    seeds = list(range(S))
    actor = SeedMLP(8, 5, 1, (64, 64), seeds=seeds, name="actor/f", share=True, normalizer=norm)
    critic = SeedMLP(8, 1, 1, (64, 64), seeds=seeds, name="critic/f", share=True, normalizer=norm)
    logits = actor(obs)
    out["net/logits"], out["net/value"] = logits, critic(obs)
    t = n // S  # [S, T] rollouts of T steps for GAE: values from the critic, rewards from the discriminator
    body = SeedMLP(13, 1, 1, (64, 64), seeds=seeds, name="discriminator/f", share=True)
    disc = TensorDictModule(
        GroupDiscriminator(norm, 5, body),
        in_keys=[("f", "observation"), ("f", "action")],
        out_keys=[("f", "logit")],
    )
    act = torch.from_numpy(np.random.default_rng(3).integers(0, 5, (n, 1)))
    dl = GAILDiscriminatorLoss(disc)
    dl.set_keys(observation=("f", "observation"), action=("f", "action"), reward=("next", "f", "reward"))
    batch = TensorDict({("f", "observation"): obs, ("f", "action"): act}, batch_size=[n])
    dl.reward(batch)
    out["disc/reward"] = batch["next", "f", "reward"]
    loss = dl(
        TensorDict(
            {
                ("agent", "observation"): obs,
                ("agent", "action"): act,
                ("expert", "observation"): obs.flip(0),
                ("expert", "action"): act.flip(0),
            },
            batch_size=[n],
        )
    )
    loss["loss_discriminator"].sum().backward()
    out["disc/loss"] = loss["loss_discriminator"].detach()
    out["disc/grad"] = torch.cat([p.grad.flatten() for p in body.parameters()])
    done = torch.zeros(S, t, 1, 1, dtype=torch.bool)
    done[:, 99::100] = True
    gtd = TensorDict(
        {
            ("f", "observation"): obs.reshape(S, t, 1, 8),
            ("next", "f", "observation"): obs.reshape(S, t, 1, 8).roll(-1, 1),
            ("next", "f", "reward"): batch["next", "f", "reward"].reshape(S, t, 1, 1),
            ("next", "f", "done"): done,
            ("next", "f", "terminated"): done,
        },
        batch_size=[S, t],
    )
    critic_td = TensorDictModule(critic, in_keys=[("f", "observation")], out_keys=[("f", "state_value")])
    gae = GAE(gamma=0.99, lmbda=1.0, value_network=critic_td)
    gae.set_keys(
        reward=("f", "reward"),
        done=("f", "done"),
        terminated=("f", "terminated"),
        value=("f", "state_value"),
        advantage=("f", "advantage"),
        value_target=("f", "value_target"),
    )
    with torch.no_grad():
        gae(gtd)
    out["gae/advantage"], out["gae/value_target"] = gtd["f", "advantage"], gtd["f", "value_target"]
    actor_td = TensorDictModule(actor, in_keys=[("f", "observation")], out_keys=[("f", "logits")])
    ppo = SeedPPOLoss(
        actor_td, critic_td, clip_epsilon=0.09, entropy_coeff=0.01, critic_coeff=0.5, normalize_advantage=True
    )
    ppo.set_keys(
        observation=("f", "observation"),
        action=("f", "action"),
        sample_log_prob=("f", "action_log_prob"),
        advantage=("f", "advantage"),
        value_target=("f", "value_target"),
        logits=("f", "logits"),
        value=("f", "state_value"),
    )
    lp = torch.log_softmax(logits.detach(), -1).gather(-1, act[..., None])[..., 0] + 0.05
    mb = TensorDict(
        {
            ("f", "observation"): obs.reshape(S, t, 1, 8),
            ("f", "action"): act.reshape(S, t, 1),
            ("f", "action_log_prob"): lp.reshape(S, t, 1),
            ("f", "advantage"): gtd["f", "advantage"],
            ("f", "value_target"): gtd["f", "value_target"],
            "mask": torch.ones(S, t, dtype=torch.bool),
        },
        batch_size=[S, t],
    )
    params = [*actor.parameters(), *critic.parameters()]
    opt = SeedAdam(params, S, 1e-3)
    for step in range(3):
        o = ppo(mb)
        opt.zero_grad()
        (o["loss_objective"] + o["loss_critic"] + o["loss_entropy"]).sum().backward()
        if step == 0:
            for key in ("loss_objective", "loss_critic", "entropy"):
                out[f"ppo/{key}"] = o[key].detach()
            out["ppo/grad"] = torch.cat([p.grad.flatten() for p in params])
        out[f"ppo/grad_norm{step}"] = clip_grad_norm_per_seed(params, 1.0, S)
        opt.step()
    out["adam/params"] = torch.cat([p.detach().flatten() for p in params])


def dump(states_path: str, path: str) -> None:
    torch.manual_seed(0)
    states = torch.load(states_path)
    out: dict[str, torch.Tensor] = {}
    ref: dict[str, torch.Tensor] = {}
    elementwise(out, ref)
    sampling(out)
    env_step(out, states["poses"])
    sonar_error(ref, states["poses"])
    learning(out, states["follower_obs"])
    torch.save({"capability": torch.backends.cpu.get_cpu_capability(), "out": out, "err": ref}, path)
    print(f"{torch.backends.cpu.get_cpu_capability()}: {len(out)} outputs -> {path}")


def compare(a_path: str, b_path: str) -> None:
    a, b = torch.load(a_path), torch.load(b_path)
    ca, cb = a["capability"], b["capability"]
    print(f"{'output':24} {'differ':>8} {'max|d|':>10} {'mean|d|':>10} {'mean d':>11}   (d = {cb} - {ca})")
    for key, x in a["out"].items():
        y = b["out"][key]
        if not torch.is_floating_point(x):
            flips = (x != y).nonzero(as_tuple=True)[0]
            line = f"{key:24} {flips.numel():>8}/{x.numel()} discrete"
            if flips.numel() and "end_reason" in key:
                pairs = torch.stack([x.flatten()[flips], y.flatten()[flips]], 1).tolist()
                line += f"  ({ca}->{cb}) {sorted({tuple(p): pairs.count(p) for p in pairs}.items())[:6]}"
            elif flips.numel() and "action" in key:
                line += (
                    f"  counts {ca} {torch.bincount(x.flatten(), minlength=5).tolist()} {cb} "
                    f"{torch.bincount(y.flatten(), minlength=5).tolist()}"
                )
            print(line)
            continue
        d = (y.double() - x.double()).flatten()
        ok = torch.isfinite(d)
        print(
            f"{key:24} {int((d != 0).sum()):>8} {d[ok].abs().max().item():10.3g} "
            f"{d[ok].abs().mean().item():10.3g} {d[ok].mean().item():11.3g}"
        )
        if key == "sample/freq":
            print(f"{'':24} {ca} {x.tolist()}\n{'':24} {cb} {y.tolist()}  (p = 0.02 0.08 0.6 0.25 0.05)")
    print("\nper-capability signed error against float64 (mean / mean |.|, in units of the output):")
    for key, ea in a["err"].items():
        eb = b["err"][key]
        fa, fb = ea[torch.isfinite(ea)], eb[torch.isfinite(eb)]
        print(
            f"{key:24} {ca}: {fa.mean().item():10.3g} / {fa.abs().mean().item():9.3g}   "
            f"{cb}: {fb.mean().item():10.3g} / {fb.abs().mean().item():9.3g}"
        )


if __name__ == "__main__":
    cmd, *args = sys.argv[1:]
    {"states": make_states, "dump": dump, "compare": compare}[cmd](*args)
