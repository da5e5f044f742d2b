"""Record scripted-expert episodes with the batched TorchRL env (the demonstrations' source)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDictBase

from magaisil.data.episode import Episode
from magaisil.data.rollout import EpisodeTracker
from magaisil.envs.experts import ExpertConfig, PipeExpert


def record_episodes(
    task: str | Path,
    expert: ExpertConfig,
    episodes: int,
    *,
    num_envs: int = 8,
    seed: int = 0,
    device: str = "cpu",
    max_batches: int = 50,
    successful_only: bool = False,
    **env_overrides: Any,
) -> tuple[list[Episode], float]:
    """Run ``expert`` until ``episodes`` episodes finished (completed ones only if ``successful_only``).

    Returns the episodes in the order they ended and the expert's success rate over every episode run.
    """
    from magaisil import make_env

    env = make_env(task, num_envs=num_envs, device=device, seed=seed, **env_overrides)
    gen = torch.Generator(device=env.device).manual_seed(seed)
    policy = PipeExpert(env.core, expert)
    policy.reset(generator=gen)
    tracker = EpisodeTracker(env.task.name, env.group_map, num_envs, env.cfg.sonar.sectors)
    out: list[Episode] = []
    successes = 0
    td = env.reset()
    for _ in range(max_batches):
        steps: list[TensorDictBase] = []
        for _ in range(env.cfg.max_steps):
            label = policy.act()
            explore = torch.rand(label.shape, generator=gen, device=env.device) < expert.exploration_epsilon
            random_action = torch.randint(env.n_actions, label.shape, generator=gen, device=env.device)
            action = torch.where(explore, random_action, label)
            td.set(("leader", "action"), action[:, :1])
            td.set(("follower", "action"), action[:, 1:])
            step, td = env.step_and_maybe_reset(td)
            step.set(("leader", "action"), label[:, :1])  # record what the expert would have done
            step.set(("follower", "action"), label[:, 1:])
            steps.append(step)
            done = step.get(("next", "done")).reshape(-1)
            if done.any():
                policy.reset(done, generator=gen)
        finished = tracker.process(torch.stack(steps, dim=1))
        successes += sum(e.success for e in finished)
        out.extend(e for e in finished if e.success or not successful_only)
        if len(out) >= episodes:
            kept = out[:episodes]
            for i, ep in enumerate(kept):
                ep.episode = i
            return kept, successes / tracker.finished
    raise RuntimeError(f"the expert finished only {len(out)} of {episodes} episodes in {max_batches} batches")
