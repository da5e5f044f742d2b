"""Throughput of the formation world: TorchRL env steps/s per batch size and sonar caster, and PettingZoo.

One env step is one environment advanced one step, so a step of a B=1024 env counts 1024. Actions are
random (drawn before timing, so the policy costs nothing), finished environments are auto-reset through
``env.step_and_maybe_reset`` as a collector would, and every configuration gets warm-up steps first. Each
configuration is timed in ``--repeats`` windows and the best one is reported: on a shared machine the
other windows measure the neighbours. Times are printed, never asserted::

    python benchmarks/env_throughput.py --task task1 --steps 2000

The compiled PettingZoo path (``fast=True``) is measured in this process, under the CPU's own capability,
and once more per ``--fast-capabilities`` entry in a fresh process with ``ATEN_CPU_CAPABILITY`` set
(inductor generates other kernels for each), one row each; a capability the CPU lacks is skipped with a
note (ATen would accept it and die of SIGILL).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from collections.abc import Callable

import numpy as np
import torch

from magaisil import make_env, make_parallel_env
from magaisil.envs.sonar import CASTERS as SONAR_CASTERS

BATCH_SIZES = (1, 64, 1024)
CASTERS = tuple(SONAR_CASTERS)  # the registry's names: "sector", "beams"


def best_seconds_per_call(
    step: Callable[[int], None], calls: int, warmup: int, repeats: int, device: torch.device
) -> float:
    """Run ``step(i)`` for ``warmup`` calls, then time ``repeats`` windows of ``calls``; the best s/call."""
    for i in range(warmup):
        step(i)
    best = float("inf")
    for r in range(repeats):
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        start = time.perf_counter()
        for i in range(calls):
            step(warmup + r * calls + i)
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        best = min(best, (time.perf_counter() - start) / calls)
    return best


def torchrl_rate(
    task: str,
    num_envs: int,
    caster: str,
    calls: int,
    warmup: int,
    repeats: int,
    device: str,
    dynamics: str = "nomoto",
) -> float:
    """Env steps/s of ``step_and_maybe_reset`` on a ``num_envs`` batch."""
    env = make_env(
        task, num_envs=num_envs, device=device, seed=0, sonar={"caster": caster}, dynamics=dynamics
    )
    total = warmup + repeats * calls
    gen = torch.Generator().manual_seed(0)
    leader = torch.randint(env.n_actions, (total, num_envs, 1), generator=gen).to(env.device)
    follower = torch.randint(env.n_actions, (total, num_envs, env.core.n_followers), generator=gen)
    follower = follower.to(env.device)
    state = {"td": env.reset()}

    def step(i: int) -> None:
        td = state["td"]
        td.set(("leader", "action"), leader[i])
        td.set(("follower", "action"), follower[i])
        _, state["td"] = env.step_and_maybe_reset(td)

    return num_envs / best_seconds_per_call(step, calls, warmup, repeats, env.device)


def core_step_ms(task: str, caster: str, calls: int, warmup: int, repeats: int, device: str) -> float:
    """Milliseconds per ``FormationCore.step`` at B=1 with auto-reset: the physics, no TorchRL face."""
    core = make_env(task, num_envs=1, device=device, seed=0, sonar={"caster": caster}).core
    gen = torch.Generator().manual_seed(0)
    total = warmup + repeats * calls
    actions = torch.randint(core.dynamics.n_actions, (total, 1, core.n_agents), generator=gen).to(core.device)

    def step(i: int) -> None:
        out = core.step(actions[i])
        done = out.terminated | out.truncated
        if bool(done.any()):
            core.reset(done)

    return 1e3 * best_seconds_per_call(step, calls, warmup, repeats, core.device)


def pettingzoo_rate(
    task: str,
    calls: int,
    warmup: int,
    repeats: int,
    device: str,
    dynamics: str = "nomoto",
) -> float:
    """Parallel-API steps/s of the eager PettingZoo face (one formation), resetting when an episode ends."""
    env = make_parallel_env(task, device=device, dynamics=dynamics)
    return parallel_env_rate(env, calls, warmup, repeats)


def mpe_rate(calls: int, warmup: int, repeats: int) -> float | None:
    """The same loop on MPE's ``simple_spread_v4`` (3 agents, discrete actions), or None without ``mpe2``."""
    try:
        from mpe2 import simple_spread_v4
    except ImportError:
        return None
    return parallel_env_rate(simple_spread_v4.parallel_env(continuous_actions=False), calls, warmup, repeats)


def parallel_env_rate(env, calls: int, warmup: int, repeats: int) -> float:
    """Steps/s of any PettingZoo ``ParallelEnv``: random actions drawn before timing, reset at episode end."""
    env.reset(seed=0)
    agents = list(env.possible_agents)
    n = env.action_space(agents[0]).n
    actions = np.random.default_rng(0).integers(n, size=(warmup + repeats * calls, len(agents))).tolist()

    def step(i: int) -> None:
        env.step(dict(zip(agents, actions[i])))
        if not env.agents:
            env.reset()

    return 1 / best_seconds_per_call(step, calls, warmup, repeats, torch.device("cpu"))


CAPABILITY_RANK = {"default": 0, "avx2": 1, "avx512": 2}  # ATEN_CPU_CAPABILITY values, each a superset


def native_capability() -> str:
    """The CPU's own capability as torch reports it, asked in a process without ATEN_CPU_CAPABILITY."""
    env = {k: v for k, v in os.environ.items() if k != "ATEN_CPU_CAPABILITY"}
    probe = "import torch; print(torch.backends.cpu.get_cpu_capability())"
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
    return out.stdout.strip()


def cpu_runs(capability: str, native: str) -> bool:
    """Whether ``ATEN_CPU_CAPABILITY=capability`` is safe here: not above the CPU's own capability."""
    own = 2 if native.startswith("AVX512") else 1 if native == "AVX2" else 0
    return CAPABILITY_RANK[capability] <= own


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--task", default="task1", help="built-in task name or task YAML path")
    parser.add_argument(
        "--steps", type=int, default=2000, help="timed env.step calls per window and configuration (at most)"
    )
    parser.add_argument(
        "--max-env-steps",
        type=int,
        default=200_000,
        help="cap on calls x B per window with the sector caster",
    )
    parser.add_argument(
        "--max-beams-env-steps",
        type=int,
        default=20_000,
        help="the same cap for the beams caster, which is much slower at large B",
    )
    parser.add_argument("--warmup", type=int, default=20, help="untimed calls before timing")
    parser.add_argument("--repeats", type=int, default=3, help="timed windows per configuration; best kept")
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=list(BATCH_SIZES))
    parser.add_argument("--casters", nargs="+", default=list(CASTERS), choices=CASTERS)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--dynamics", nargs="+", default=["nomoto", "manoeuvring"], help="vehicle models")
    parser.add_argument("--no-fast", action="store_true", help="skip the compiled batch-1 PettingZoo path")
    parser.add_argument(
        "--fast-capabilities",
        nargs="*",
        default=["avx2", "default"],
        choices=list(CAPABILITY_RANK),
        help="rerun the fast=True rows in a fresh process per ATEN_CPU_CAPABILITY (none: skip)",
    )
    parser.add_argument(
        "--only-fast", action="store_true", help="only the fast=True rows, labelled with the capability"
    )
    args = parser.parse_args()

    def row(face: str, caster: str, b: int, calls: int, rate: float, dynamics: str = "nomoto") -> None:
        print(
            f"{face:<28}{dynamics:<13}{caster:<8}{b:>6}{calls:>7}{rate:>14,.0f}{1e3 * b / rate:>10.3f}",
            flush=True,
        )

    def fast_rows(label: str) -> None:
        for dynamics in args.dynamics:
            env = make_parallel_env(args.task, device=args.device, dynamics=dynamics, fast=True)
            rate = parallel_env_rate(env, args.steps, args.warmup, args.repeats)
            face = label + ("" if env.compiled else " (eager fallback)")
            row(face, "sector", 1, args.steps, rate, dynamics)

    capability = torch.backends.cpu.get_cpu_capability()
    if args.only_fast:
        fast_rows(f"pettingzoo fast {os.environ.get('ATEN_CPU_CAPABILITY', capability.lower())}")
        return
    print(
        f"task={args.task} device={args.device} torch={torch.__version__} "
        f"threads={torch.get_num_threads()} repeats={args.repeats} cpu_capability={capability}"
    )
    print(f"{'face':<28}{'dynamics':<13}{'caster':<8}{'B':>6}{'calls':>7}{'env steps/s':>14}{'ms/call':>10}")

    for caster in args.casters:
        cap = args.max_env_steps if caster == "sector" else args.max_beams_env_steps
        for dynamics in args.dynamics if caster == "sector" else ["nomoto"]:
            for b in args.batch_sizes:
                calls = max(10, min(args.steps, cap // b))
                warmup = min(args.warmup, calls)
                rate = torchrl_rate(args.task, b, caster, calls, warmup, args.repeats, args.device, dynamics)
                row("torchrl", caster, b, calls, rate, dynamics)
    for caster in args.casters:
        ms = core_step_ms(args.task, caster, args.steps, args.warmup, args.repeats, args.device)
        row("core.step", caster, 1, args.steps, 1e3 / ms)
    # The PettingZoo face against MPE in this process, same loop: one env, random actions, resets.
    mpe = mpe_rate(args.steps, args.warmup, args.repeats)
    if mpe is not None:
        row("mpe simple_spread_v4", "-", 1, args.steps, mpe, "-")
    for dynamics in args.dynamics:
        rate = pettingzoo_rate(args.task, args.steps, args.warmup, args.repeats, args.device, dynamics)
        row("pettingzoo", "sector", 1, args.steps, rate, dynamics)
    if args.no_fast:
        return
    fast_rows(f"pettingzoo fast native {capability.lower()}")
    native = native_capability() if args.fast_capabilities else ""
    for cap in args.fast_capabilities:
        if not cpu_runs(cap, native):
            print(f"pettingzoo fast {cap}: skipped, this CPU ({native}) lacks it", flush=True)
            continue
        child = [sys.executable, __file__, "--only-fast", "--task", args.task, "--steps", str(args.steps)]
        child += ["--warmup", str(args.warmup), "--repeats", str(args.repeats), "--device", args.device]
        child += ["--dynamics", *args.dynamics]
        subprocess.run(child, env={**os.environ, "ATEN_CPU_CAPABILITY": cap}, check=True)


if __name__ == "__main__":
    main()
