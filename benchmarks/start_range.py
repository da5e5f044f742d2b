"""Which start offsets can the experts handle? The measurement behind conf/evaluate.yaml's perturbed range.

For a grid of ``env.start`` ranges (lateral 0..9 m, heading 0..30 deg), each scripted expert (optimal and
sub-optimal, with the exploration they record with) drives ``--episodes`` formations from seeded perturbed
starts on each task; a cell's number is the share of first episodes that succeed. Beside it, the spread the
shipped sub-optimal demonstrations of Task I themselves visit on the straights (more than 15 m from a
bend): the 95th percentile of each AUV's distance from the centerline and of its heading off the
centerline's. The evaluation's range is the largest cell in which the optimal expert still succeeds in
>= 95 % of the starts on every task and that lies within that spread (a start the demonstrations show)::

    .venv/bin/python benchmarks/start_range.py --episodes 100

The sub-optimal expert is recorded beside it, not used to choose: it fails a third of Task I and II's fixed
starts already (conf/expert/suboptimal.yaml).
"""

from __future__ import annotations

import argparse
import itertools

import torch

from magaisil.envs.config import env_config
from magaisil.envs.core import FormationCore
from magaisil.envs.experts import PipeExpert, load_expert_config
from magaisil.envs.geometry import load_task

LATERAL = (0.0, 3.0, 6.0, 9.0)  # m
HEADING = (0.0, 10.0, 20.0, 30.0)  # deg
TASKS = ("task1", "task2", "task3")
EXPERTS = ("optimal", "suboptimal")
THRESHOLD = 0.95  # the optimal expert's success a range must keep
BEND_MARGIN = 15.0  # m of arc either side of a bend left out of the demonstrations' spread


def success_rate(
    task: str, expert: str, lateral: float, heading_deg: float, episodes: int, seed: int
) -> float:
    """The share of ``episodes`` first episodes from seeded starts in the range that the expert completes."""
    cfg = env_config({"start": {"lateral": lateral, "heading_deg": heading_deg}})
    core = FormationCore(load_task(task), cfg, episodes)
    core.seed(seed)
    core.reset()
    ecfg = load_expert_config(expert)
    policy = PipeExpert(core, ecfg)
    gen = torch.Generator().manual_seed(seed)
    policy.reset(generator=gen)
    ended = torch.zeros(episodes, dtype=torch.bool)
    success = torch.zeros(episodes, dtype=torch.bool)
    for _ in range(cfg.max_steps):
        label = policy.act()
        explore = torch.rand(label.shape, generator=gen) < ecfg.exploration_epsilon
        action = torch.where(
            explore, torch.randint(core.dynamics.n_actions, label.shape, generator=gen), label
        )
        out = core.step(action)
        success |= out.success & ~ended
        ended |= out.done
        if ended.all():
            break
    return float(success.float().mean())


def demo_spread(task: str = "task1", expert: str = "suboptimal") -> tuple[float, float]:
    """The 95th percentile of |lateral offset| (m) and |heading off the centerline's| (deg) over every AUV's
    poses of the shipped demonstrations, away from the bends."""
    from magaisil.data.demos import demo_paths
    from magaisil.data.episode import load_episodes
    from magaisil.envs.core import wrap_angle

    core = FormationCore(load_task(task), env_config(), 1)
    lateral, heading = [], []
    for ep in load_episodes(demo_paths(task, expert)[1]):
        for traj in ep.agents.values():
            pos, head = torch.from_numpy(traj.positions), torch.from_numpy(traj.headings)
            s = core.arc_length(pos)
            point, direction = core.centerline_point(s)
            keep = ((s[:, None] - core._cum[1:-1]).abs() > BEND_MARGIN).all(-1)
            normal = torch.stack([-direction[:, 1], direction[:, 0]], dim=-1)
            lateral.append(((pos - point) * normal).sum(-1)[keep])
            heading.append(wrap_angle(head - torch.atan2(direction[:, 1], direction[:, 0]))[keep])
    lat, head = torch.cat(lateral).abs(), torch.cat(heading).abs().rad2deg()
    return float(torch.quantile(lat, 0.95)), float(torch.quantile(head, 0.95))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200, help="starts per cell")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    table: dict[tuple[str, str, float, float], float] = {}
    print(f"success of {args.episodes} seeded starts per cell (seed {args.seed}); lateral m, heading deg")
    for expert, task in itertools.product(EXPERTS, TASKS):
        print(f"{expert} {task}:  " + "  ".join(f"{h:>5.0f}" for h in HEADING))
        for lat in LATERAL:
            row = []
            for head in HEADING:
                rate = success_rate(task, expert, lat, head, args.episodes, args.seed)
                table[expert, task, lat, head] = rate
                row.append(f"{rate:5.0%}")
            print(f"  lateral {lat:3.0f}:  " + "  ".join(row))
    lat_cap, head_cap = demo_spread()
    print(
        f"sub-optimal demonstrations of task1 on the straights, 95th percentile: lateral {lat_cap:.1f} m, "
        f"heading {head_cap:.1f} deg"
    )
    ok = {
        (lat, head)
        for lat, head in itertools.product(LATERAL, HEADING)
        if all(table["optimal", t, lat, head] >= THRESHOLD for t in TASKS)
    }
    # cells every smaller one of which also holds (the ranges are nested), within the demonstrated spread
    # (rounded to the metre and the degree)
    nested = [
        (lat, head)
        for lat, head in ok
        if lat <= round(lat_cap)
        and head <= round(head_cap)
        and all((la, he) in ok for la in LATERAL for he in HEADING if la <= lat and he <= head)
    ]
    best = max(nested, key=lambda c: (c[0] / LATERAL[-1] + c[1] / HEADING[-1], c))
    print(
        f"largest range with the optimal expert >= {THRESHOLD:.0%} on every task, within the demonstrated "
        f"spread: lateral {best[0]} m, heading {best[1]} deg"
    )


if __name__ == "__main__":
    main()
