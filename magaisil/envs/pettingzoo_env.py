"""The PettingZoo face: a ``ParallelEnv`` over one formation of the shared :class:`FormationCore`.

Agents are ``leader_0``, ``follower_0``, ... ; rewards are the paper's evaluation rewards (the only
rewards the world defines); ``infos`` carry ``end_reason`` and ``success`` once an episode ends.

One env pays torch's per-op dispatch on every op of a step (about a hundred for Nomoto, a few hundred for
the manoeuvring model's RK4), which is what makes a batch-1 step slow, not arithmetic: MPE's numpy
``simple_spread_v4`` runs ~3.7k steps/s here, the eager step 2.4k (Nomoto) and 0.6k (manoeuvring).
``fast=True`` is the path that suits batch 1: the same core step compiled once by ``torch.compile``
(inductor fuses it into a few C++ kernels; the first env of a machine compiles for ~30-40 s, later ones
reuse the on-disk cache in a few seconds): 4.9k and 3.8k steps/s, both above MPE, on the machine of
those figures; on a shared 2-core AVX2 EPYC 2.8k and 2.1k against MPE's 2.4k in the same run
(benchmarks/env_throughput.py, which also times it under ATEN_CPU_CAPABILITY=avx2 and =default).
Under every CPU capability it gives the batched core's step to 1e-5 from the same state, and the same
episodes (end reasons, lengths) over random runs with resets, whose floats drift apart by float32
rounding only (at most 4e-4 in 10,000 steps; tests/test_envs_pettingzoo_env.py). The default
``fast=False`` keeps the eager step. Where ``torch.compile`` is unavailable or fails (no C compiler, an
inductor error at compile or first call), ``fast=True`` warns once, in one line, and runs the eager step.
"""

from __future__ import annotations

import functools
import warnings
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from pettingzoo import ParallelEnv

from magaisil.envs.config import EnvConfig
from magaisil.envs.core import END_REASONS, FormationCore
from magaisil.envs.geometry import Task


class FormationParallelEnv(ParallelEnv):
    metadata = {"render_modes": ["rgb_array"], "name": "magaisil_formation_v0", "is_parallelizable": True}

    def __init__(
        self,
        task: Task,
        cfg: EnvConfig,
        render_mode: str | None = None,
        device: torch.device | str = "cpu",
        fast: bool = False,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be one of [None, 'rgb_array'], got {render_mode!r}")
        self.task, self.cfg, self.render_mode = task, cfg, render_mode
        self.core = FormationCore(task, cfg, 1, device)
        self._core_step = _FastStep(self.core) if fast else self.core.step
        self.possible_agents = ["leader_0"] + [f"follower_{i}" for i in range(cfg.num_followers)]
        self.agents: list[str] = []
        r = cfg.sonar.max_range
        sonar_low = np.zeros(cfg.sonar.sectors, np.float32)  # float32 bounds: float64 ones make gym warn
        sonar_high = np.full(cfg.sonar.sectors, r, np.float32)
        self._obs_spaces = {"leader_0": spaces.Box(sonar_low, sonar_high, dtype=np.float32)}
        follower_low = np.concatenate([[0.0, -np.pi], sonar_low]).astype(np.float32)
        follower_high = np.concatenate([[np.inf, np.pi], sonar_high]).astype(np.float32)
        for name in self.possible_agents[1:]:
            self._obs_spaces[name] = spaces.Box(follower_low, follower_high, dtype=np.float32)
        self._n_actions = self.core.dynamics.n_actions
        # Layout of the one array each step brings back from the device: leader obs, follower obs, rewards.
        n_leader, n_follower = cfg.sonar.sectors, cfg.sonar.sectors + 2
        bounds = np.cumsum([0, n_leader] + [n_follower] * cfg.num_followers)
        self._slices = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        self._reward_at = int(bounds[-1])

    @property
    def compiled(self) -> bool:
        """Whether steps run the compiled core step: ``fast=True`` and torch.compile has not failed."""
        return isinstance(self._core_step, _FastStep) and self._core_step.compiled

    @functools.cache  # noqa: B019 - PettingZoo's documented pattern; one env per instance
    def observation_space(self, agent: str) -> spaces.Space:
        return self._obs_spaces[agent]

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Space:
        """``Discrete(5)`` by default; action i is :attr:`action_names` [i] (turn_left_1, turn_left_2,
        go_straight, turn_right_1, turn_right_2: the rudder angles of conf/env/default.yaml)."""
        return spaces.Discrete(self._n_actions)

    @property
    def action_names(self) -> tuple[str, ...]:
        """What each action index does, the same for every agent."""
        return tuple(self.cfg.actions.names)

    def _unpack(
        self, leader_obs: torch.Tensor, follower_obs: torch.Tensor, *extra: torch.Tensor
    ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Observations per agent and the ``extra`` values, from one packed device-to-host transfer.

        The arrays are views of a fresh array each call, so earlier observations are never overwritten.
        """
        parts = [leader_obs.reshape(-1), follower_obs.reshape(-1), *(e.reshape(-1) for e in extra)]
        packed = torch.cat(parts).cpu().numpy()
        obs = {name: packed[sl] for name, sl in zip(self.possible_agents, self._slices)}
        return obs, packed[self._reward_at :]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self.core.seed(seed)
        self.core.reset()
        self.agents = list(self.possible_agents)
        obs, _ = self._unpack(self.core.leader_obs, self.core.follower_obs)
        return obs, {a: {} for a in self.agents}

    def step(self, actions: dict[str, int]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        try:
            act = [[int(actions[a]) for a in self.possible_agents]]
        except KeyError:
            missing = sorted(set(self.agents) - set(actions))
            raise ValueError(f"actions missing for agents {missing}") from None
        out = self._core_step(torch.tensor(act, device=self.core.device))
        obs, extra = self._unpack(out.leader_obs, out.follower_obs, out.eval_reward, out.end_reason.float())
        reason = END_REASONS[int(extra[-1])]
        rewards = {a: float(r) for a, r in zip(self.possible_agents, extra[:-1])}
        terminated, truncated = reason not in ("running", "truncated"), reason == "truncated"
        agents = self.agents
        terms = dict.fromkeys(agents, terminated)
        truncs = dict.fromkeys(agents, truncated)
        if terminated or truncated:
            infos = {a: {"end_reason": reason, "success": reason == "success"} for a in agents}
            self.agents = []
        else:
            infos = {a: {} for a in agents}
        return obs, rewards, terms, truncs, infos

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        from magaisil.envs.render import render_frame

        c = self.core
        courses = None
        if c.dynamics.has_sideslip:  # heading and course differ: draw both
            velocity = c.dynamics.ground_velocity(c.heading)[0]
            courses = torch.atan2(velocity[:, 1], velocity[:, 0]).cpu().numpy()
        return render_frame(
            self.task, c.position[0].cpu().numpy(), c.heading[0].cpu().numpy(), courses=courses
        )

    def state(self) -> np.ndarray:
        """Global state: every AUV's (x, y, heading)."""
        c = self.core
        return torch.cat([c.position[0], c.heading[0, :, None]], dim=-1).flatten().cpu().numpy()

    def close(self) -> None:
        pass


class _FastStep:
    """``core.step`` compiled by ``torch.compile`` for batch 1, or the eager step where that fails.

    Compiling is lazy: a missing C compiler or an inductor error shows at the first call. Then this warns
    once, in one line, puts the core back as it was before the call (state tensors are replaced, never
    written in place, so keeping the attribute dicts and the generators' states is enough) and runs the
    eager step from then on, in the formulation of ``fast=False``: ``fast=True`` never fails where
    ``fast=False`` runs. Calls after the first one that succeeded are not guarded.
    """

    def __init__(self, core: FormationCore) -> None:
        self.core, self.compiled, self._checked = core, True, False
        core.dynamics.pointwise = True  # the formulation that fuses under torch.compile
        try:
            self._step = torch.compile(core.step, dynamic=False, options=_isa_options())
        except Exception as err:  # e.g. torch.compile unsupported on this Python
            self._fall_back(err)

    def _fall_back(self, err: Exception) -> None:
        err = getattr(err, "inner_exception", None) or err  # inductor wraps the compiler's error
        reason = (str(err).strip().splitlines() or [""])[0][:200]
        warnings.warn(
            f"make_parallel_env(fast=True): torch.compile failed ({type(err).__name__}: {reason}); "
            "running the eager step",
            RuntimeWarning,
            stacklevel=4,
        )
        self.core.dynamics.pointwise = False
        self._step, self.compiled, self._checked = self.core.step, False, True

    def __call__(self, action: torch.Tensor):
        if self._checked:
            return self._step(action)
        core = self.core
        saved = dict(vars(core)), dict(vars(core.dynamics)), [g.get_state() for g in core.generators]
        try:
            out = self._step(action)
        except Exception as err:
            for obj, attrs in zip((core, core.dynamics), saved[:2]):
                vars(obj).clear()
                vars(obj).update(attrs)
            for g, state in zip(core.generators, saved[2]):
                g.set_state(state)
            self._fall_back(err)
            return self._step(action)
        self._checked = True
        return out


def _isa_options() -> dict[str, int]:
    """Inductor's choice of vector ISA (it follows ATEN_CPU_CAPABILITY), stated as ``cpp.simdlen``.

    torch 2.13's on-disk FX graph cache leaves ATEN_CPU_CAPABILITY out of its key: a graph compiled under
    AVX2 is found again under ``default`` and its vectorised C++ fails to compile without the vector
    headers. Stating the width (0: no vectorisation) puts the choice in the key; it changes no kernel.
    """
    try:
        from torch._inductor.cpu_vec_isa import pick_vec_isa

        return {"cpp.simdlen": int(pick_vec_isa().bit_width())}
    except Exception:  # a private API: without it, inductor's own default
        return {}
