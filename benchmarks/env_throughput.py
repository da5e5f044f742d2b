"""Throughput of the formation world: TorchRL env steps/s per batch size and sonar caster, and PettingZoo.

One env step is one environment advanced one step, so a step of a B=1024 env counts 1024. Actions are
random (drawn before timing, so the policy costs nothing), finished environments are auto-reset through
``env.step_and_maybe_reset`` as a collector would, and every configuration gets warm-up steps first.
Times are printed, never asserted::

    python benchmarks/env_throughput.py --task task1 --steps 2000
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from magaisil import make_env, make_parallel_env

BATCH_SIZES = (1, 64, 1024)
CASTERS = ("sector", "beams")


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def torchrl_rate(task: str, num_envs: int, caster: str, calls: int, warmup: int, device: str) -> float:
    """Env steps/s of ``calls`` timed ``step_and_maybe_reset`` calls of a ``num_envs`` batch."""
    env = make_env(task, num_envs=num_envs, device=device, seed=0, sonar={"caster": caster})
    n = env.n_actions
    gen = torch.Generator().manual_seed(0)
    total = warmup + calls
    leader = torch.randint(n, (total, num_envs, 1), generator=gen).to(env.device)
    follower = torch.randint(n, (total, num_envs, env.core.n_followers), generator=gen).to(env.device)
    td = env.reset()
    start = 0.0
    for i in range(total):
        if i == warmup:
            _sync(env.device)
            start = time.perf_counter()
        td.set(("leader", "action"), leader[i])
        td.set(("follower", "action"), follower[i])
        _, td = env.step_and_maybe_reset(td)
    _sync(env.device)
    return calls * num_envs / (time.perf_counter() - start)


def core_step_ms(task: str, caster: str, calls: int, warmup: int, device: str) -> float:
    """Milliseconds per ``FormationCore.step`` at B=1 with auto-reset: the physics, no TorchRL face."""
    core = make_env(task, num_envs=1, device=device, seed=0, sonar={"caster": caster}).core
    gen = torch.Generator().manual_seed(0)
    actions = torch.randint(core.dynamics.n_actions, (warmup + calls, 1, core.n_agents), generator=gen)
    actions = actions.to(core.device)
    start = 0.0
    for i in range(warmup + calls):
        if i == warmup:
            _sync(core.device)
            start = time.perf_counter()
        out = core.step(actions[i])
        done = out.terminated | out.truncated
        if bool(done.any()):
            core.reset(done)
    _sync(core.device)
    return 1e3 * (time.perf_counter() - start) / calls


def pettingzoo_rate(task: str, calls: int, warmup: int, device: str) -> float:
    """Parallel-API steps/s of the PettingZoo face (one formation), resetting when the episode ends."""
    env = make_parallel_env(task, device=device)
    env.reset(seed=0)
    agents = list(env.possible_agents)
    n = env.action_space(agents[0]).n
    actions = np.random.default_rng(0).integers(n, size=(warmup + calls, len(agents))).tolist()
    start = 0.0
    for i in range(warmup + calls):
        if i == warmup:
            start = time.perf_counter()
        env.step(dict(zip(agents, actions[i])))
        if not env.agents:
            env.reset()
    return calls / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="task1", help="built-in task name or task YAML path")
    parser.add_argument("--steps", type=int, default=2000,
                        help="timed env.step calls per configuration (at most)")
    parser.add_argument("--max-env-steps", type=int, default=200_000,
                        help="cap on calls x B per configuration with the sector caster")
    parser.add_argument("--max-beams-env-steps", type=int, default=20_000,
                        help="the same cap for the beams caster, which is much slower at large B")
    parser.add_argument("--warmup", type=int, default=20, help="untimed calls before timing")
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=list(BATCH_SIZES))
    parser.add_argument("--casters", nargs="+", default=list(CASTERS), choices=CASTERS)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()

    print(f"task={args.task} device={args.device} torch={torch.__version__} "
          f"threads={torch.get_num_threads()}")
    print(f"{'face':<12}{'caster':<8}{'B':>6}{'calls':>7}{'env steps/s':>14}{'ms/call':>10}")
    for caster in args.casters:
        cap = args.max_env_steps if caster == "sector" else args.max_beams_env_steps
        for b in args.batch_sizes:
            calls = max(10, min(args.steps, cap // b))
            warmup = min(args.warmup, calls)
            rate = torchrl_rate(args.task, b, caster, calls, warmup, args.device)
            ms = 1e3 * b / rate
            print(f"{'torchrl':<12}{caster:<8}{b:>6}{calls:>7}{rate:>14,.0f}{ms:>10.3f}", flush=True)
    for caster in args.casters:
        ms = core_step_ms(args.task, caster, args.steps, args.warmup, args.device)
        print(f"{'core.step':<12}{caster:<8}{1:>6}{args.steps:>7}{1e3 / ms:>14,.0f}{ms:>10.3f}", flush=True)
    rate = pettingzoo_rate(args.task, args.steps, args.warmup, args.device)
    print(f"{'pettingzoo':<12}{'sector':<8}{1:>6}{args.steps:>7}{rate:>14,.0f}{1e3 / rate:>10.3f}")


if __name__ == "__main__":
    main()
