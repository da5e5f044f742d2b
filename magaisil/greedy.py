"""Where a policy's argmax and its sampled version part: ``python -m magaisil.greedy <run dir>``.

The paper's test runs the argmax of the policy from one fixed start, so a seed's greedy result is one
trajectory. Along that trajectory this module records, per step, both groups' action probabilities, the
follower's heading deviation a_F and distance g_F, and the rudder angle the argmax commands against the
mean rudder angle of the sampled policy. It then branches: from the greedy trajectory's state at step t
(reached by replaying its argmax actions: the world is deterministic without disturbances) it samples the
policy ``samples`` times to the end, so the success of the sampled continuation says, step by step, whether
the greedy trajectory can still be saved; the first step from which no continuation succeeds is where it
becomes unrecoverable. :func:`success_rates` is the per-seed summary: the stochastic and the greedy success
of a checkpoint from the fixed start. The figure is :func:`magaisil.plotting.greedy.plot_greedy_trace`.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from magaisil.envs.core import END_REASONS


@dataclass
class GreedyTrace:
    """The greedy trajectory of one checkpoint on one task, and its sampled branches (numpy, per step)."""

    task: str
    action_names: list[str]
    rudder_deg: list[float]
    probs: dict[str, np.ndarray]  # group -> [T, n_actions] (the group's first agent)
    heading_deviation_deg: np.ndarray  # [T] a_F of follower_0 at each step's observation
    leader_distance: np.ndarray  # [T] g_F of follower_0
    greedy_end: str
    greedy_success: bool
    branch_steps: np.ndarray  # [n_branch] steps from which the policy is sampled
    branch_success: np.ndarray  # [n_branch] success rate of the sampled continuations
    sampled_heading_deg: np.ndarray  # [samples, T_max] a_F of the fully sampled episodes (nan after the end)
    sampled_success: float  # success rate of the fully sampled episodes (branch at step 0)

    @property
    def steps(self) -> int:
        return len(self.heading_deviation_deg)

    def unrecoverable_step(self) -> int | None:
        """The first branch step from which no sampled continuation succeeds, at it and at every later branch;
        None when the greedy run succeeds or some continuation succeeds up to its last branch."""
        if self.greedy_success:
            return None
        alive = np.flatnonzero(self.branch_success > 0)
        later = self.branch_steps[self.branch_steps > (self.branch_steps[alive[-1]] if len(alive) else -1)]
        return int(later[0]) if len(later) else None

    def parting_step(self, threshold: float = 0.5) -> int | None:
        """The first step at which the follower's most likely action has probability below ``threshold``:
        where the argmax stops describing what the sampled policy does."""
        low = np.flatnonzero(self.probs["follower"].max(-1) < threshold)
        return int(low[0]) if len(low) else None

    def summary(self) -> dict[str, Any]:
        """The trace's numbers for ``trace.json`` (lists, not arrays)."""
        out = {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in asdict(self).items()}
        out["probs"] = {g: p.tolist() for g, p in self.probs.items()}
        out["sampled_heading_deg"] = np.where(
            np.isnan(self.sampled_heading_deg), None, self.sampled_heading_deg
        ).tolist()
        return out | {"unrecoverable_step": self.unrecoverable_step(), "parting_step": self.parting_step()}


def _env_and_policy(checkpoint: Path, task_name: str, num_envs: int, seed: int, perturbed: bool = False):
    """The checkpoint's actors on ``num_envs`` copies of the task, in the training run's world; with
    ``perturbed``, from magaisil.evaluate's seeded perturbed starts."""
    from magaisil.envs.geometry import load_task
    from magaisil.evaluate import checkpoint_file, env_and_policy

    return env_and_policy(
        checkpoint_file(checkpoint), load_task(task_name), num_envs=num_envs, seed=seed, perturbed=perturbed
    )


def rule_success(
    checkpoint: str | Path, task: str, rule: str, starts: int = 1, perturbed: bool = False, seed: int = 0
) -> float:
    """The success rate of the deterministic test ``rule`` from the fixed start (``starts`` = 1) or from
    ``starts`` perturbed starts (the same starts as magaisil.evaluate's with the same seed)."""
    env, policy = _env_and_policy(Path(checkpoint), task, starts, seed, perturbed)
    (_, success, _), _ = _first_done(env, policy, np.full(starts, np.inf), rule=rule)
    return float(success.mean())


def trace_greedy(
    checkpoint: str | Path, task: str = "task1", *, samples: int = 20, stride: int = 5, seed: int = 0
) -> GreedyTrace:
    """Run the greedy trajectory (environment 0) and, in the same batch, ``samples`` sampled continuations
    from every ``stride``-th step of it (the greedy trajectory's length is found by a first greedy run)."""
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    env, policy = _env_and_policy(Path(checkpoint), task, 1, seed)
    (first_end, _, _), _ = _first_done(env, policy, np.array([np.inf]))
    length = int(first_end[0]) + 1
    branch_steps = np.arange(0, length, stride)
    starts = np.concatenate([[np.inf], np.repeat(branch_steps, samples)])
    env, policy = _env_and_policy(Path(checkpoint), task, len(starts), seed)
    torch.manual_seed(seed)
    with set_exploration_type(ExplorationType.RANDOM):
        ends, records = _first_done(env, policy, starts, record=True)
    t_end, success, reason = ends
    probs = {g: np.stack([r[g][0, 0] for r in records[: t_end[0] + 1]]) for g in env.group_map}
    obs = np.stack([r["follower_obs"][:, 0] for r in records])  # [T, B, 8]
    full = slice(1, 1 + samples)  # the branches at step 0: fully sampled episodes
    heading = np.degrees(obs[:, full, 1]).T.copy()
    heading[np.arange(heading.shape[1])[None] > t_end[full, None]] = np.nan
    branch = success[1:].reshape(len(branch_steps), samples).mean(1)
    return GreedyTrace(
        task=task,
        action_names=list(env.action_names),
        rudder_deg=[float(x) for x in env.cfg.actions.upper_rudder_deg],
        probs=probs,
        heading_deviation_deg=np.degrees(obs[: t_end[0] + 1, 0, 1]),
        leader_distance=obs[: t_end[0] + 1, 0, 0],
        greedy_end=reason[0],
        greedy_success=bool(success[0]),
        branch_steps=branch_steps,
        branch_success=branch,
        sampled_heading_deg=heading,
        sampled_success=float(branch[0]),
    )


RULES = ("argmax", "mean_rudder")


def deterministic_action(logits, rule: str, rudder):
    """The action a deterministic test plays: ``argmax``, the policy's most likely action (the paper's
    greedy test), or ``mean_rudder``, the action whose rudder angle is nearest the mean rudder angle of the
    sampled policy (the mode of the policy smoothed over the ordered rudder angles)."""
    import torch

    if rule == "argmax":
        return logits.argmax(-1)
    if rule != "mean_rudder":
        raise ValueError(f"rule must be one of {RULES}, got {rule!r}")
    mean = torch.softmax(logits, -1) @ rudder
    return (mean[..., None] - rudder).abs().argmin(-1)


def _first_done(env, policy, starts: np.ndarray, record: bool = False, rule: str = "argmax"):
    """Step every environment until each one's first episode ends; environment b plays the deterministic
    ``rule`` before step ``starts[b]`` and the policy's sample from it on. Returns ((end step, success, end
    reason) per environment, per-step records of probabilities and follower observations when ``record``)."""
    import torch

    b = len(starts)
    start_t = torch.as_tensor(starts)
    t_end = np.full(b, -1)
    success = np.zeros(b, dtype=bool)
    reason = [""] * b
    records: list[dict[str, np.ndarray]] = []
    rudder = torch.tensor(env.cfg.actions.upper_rudder_deg, dtype=torch.float32)
    td = env.reset()
    with torch.no_grad():
        for t in range(env.cfg.max_steps):
            td = policy(td)
            greedy_now = (t < start_t)[:, None]
            row: dict[str, np.ndarray] = {"follower_obs": td.get(("follower", "observation")).numpy().copy()}
            for g in env.group_map:
                logits = td.get((g, "logits"))
                row[g] = torch.softmax(logits, -1).numpy()
                fixed = deterministic_action(logits, rule, rudder)
                action = torch.where(greedy_now, fixed, td.get((g, "action")))
                td.set((g, "action"), action)
            if record:
                records.append(row)
            step, td = env.step_and_maybe_reset(td)
            done = step.get(("next", "done"))[:, 0].numpy()
            new = done & (t_end < 0)
            t_end[new] = t
            success[new] = step.get(("next", "success"))[new, 0].numpy()
            for i in np.flatnonzero(new):
                reason[i] = END_REASONS[int(step.get(("next", "end_reason"))[i, 0])]
            if (t_end >= 0).all():
                break
    t_end[t_end < 0] = env.cfg.max_steps - 1
    return (t_end, success, reason), records


def success_rates(
    checkpoint: str | Path, task: str = "task1", episodes: int = 20, seed: int = 0, perturbed: bool = False
) -> dict:
    """A checkpoint's greedy success (one trajectory from the fixed start) and its stochastic success
    (``episodes`` sampled episodes from it), through the project's evaluation; with ``perturbed`` also both
    from ``episodes`` seeded perturbed starts (magaisil.evaluate's range)."""
    from magaisil.envs.geometry import load_task
    from magaisil.evaluate import checkpoint_file, evaluate_checkpoint

    ckpt, t = checkpoint_file(checkpoint), load_task(task)

    def rate(**kw: Any) -> float:
        return float(np.mean([e.success for e in evaluate_checkpoint(ckpt, t, seed=seed, **kw)]))

    greedy = evaluate_checkpoint(ckpt, t, episodes=1, greedy=True, seed=seed)[0]
    out = {
        "greedy_success": float(greedy.success),
        "greedy_end": greedy.end_reason,
        "sampled_success": rate(episodes=episodes, greedy=False),
    }
    if perturbed:
        out["perturbed_greedy"] = rate(episodes=episodes, greedy=True, perturbed=True)
        out["perturbed_sampled"] = rate(episodes=episodes, greedy=False, perturbed=True)
    return out


def training_return(run_dir: Path, tracking_uri: str) -> dict[str, float]:
    """The run's final training return per agent (the mean of its last FINAL_EPISODES training episodes'
    evaluation return, as the report reads it), from the MLflow run tagged with ``run_dir``."""
    from mlflow.tracking import MlflowClient

    from magaisil.report.rows import FINAL_EPISODES
    from magaisil.report.runs import metric_series

    client = MlflowClient(tracking_uri=tracking_uri)
    exps = [e.experiment_id for e in client.search_experiments()]
    found = []
    for tag in dict.fromkeys((str(run_dir), str(run_dir.resolve()))):  # as given, or absolute
        found = found or client.search_runs(exps, f"tags.run_dir = '{tag}'", max_results=1)
    if not found:
        raise LookupError(f"{run_dir}: no MLflow run tagged with it in {tracking_uri}")
    run = found[0]
    agents = sorted(k.removeprefix("eval_return.") for k in run.data.metrics if k.startswith("eval_return."))
    rid = run.info.run_id
    return {
        a: float(np.nanmean(metric_series(client, rid, f"eval_return.{a}")[-FINAL_EPISODES:])) for a in agents
    }


SEED_COLUMNS = (
    "seed",
    "train_leader_0",
    "train_follower_0",
    "sampled_task1",
    "greedy_task1",
    "greedy_task2",
    "greedy_task3",
    "greedy_end_task1",
    "perturbed_greedy_task1",
    "perturbed_sampled_task1",
    "mean_rudder_task1",
    "mean_rudder_task2",
    "mean_rudder_task3",
    "perturbed_mean_rudder_task1",
)


def seed_table(
    batch: Path, tracking_uri: str, episodes: int = 20, perturbed: bool = False
) -> list[dict[str, Any]]:
    """Per seed run ``batch/seed<k>``: its training return, its sampled success on Task I over ``episodes``
    episodes and its greedy success on Tasks I-III, each from the paper's fixed start, by the argmax and by
    the mean-rudder rule; with ``perturbed`` also Task I's from ``episodes`` perturbed starts."""
    rows = []
    runs = sorted(batch.glob("seed*/checkpoint.pt"), key=lambda p: int(p.parent.name.removeprefix("seed")))
    for ckpt in runs:
        ret = training_return(ckpt.parent, tracking_uri)
        row: dict[str, Any] = {"seed": int(ckpt.parent.name.removeprefix("seed"))}
        row |= {f"train_{a}": round(v, 2) for a, v in ret.items()}
        for task in ("task1", "task2", "task3"):
            first = task == "task1"
            rates = success_rates(ckpt, task, episodes if first else 1, perturbed=perturbed and first)
            if first:
                row["sampled_task1"] = rates["sampled_success"]
                row["greedy_end_task1"] = rates["greedy_end"]
                if perturbed:
                    row["perturbed_greedy_task1"] = rates["perturbed_greedy"]
                    row["perturbed_sampled_task1"] = rates["perturbed_sampled"]
            row[f"greedy_{task}"] = rates["greedy_success"]
            row[f"mean_rudder_{task}"] = rule_success(ckpt, task, "mean_rudder")
        if perturbed:
            row["perturbed_mean_rudder_task1"] = rule_success(ckpt, "task1", "mean_rudder", episodes, True)
        rows.append(row)
    return rows


def write_seed_table(rows: list[dict[str, Any]], path: Path) -> Path:
    import csv

    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=[c for c in SEED_COLUMNS if c in rows[0]])
        w.writeheader()
        w.writerows(rows)
    return path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m magaisil.greedy", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("trace", help="the figure and trace of one run's greedy trajectory")
    t.add_argument("checkpoint", help="a run dir or its checkpoint.pt")
    t.add_argument("--task", default="task1")
    t.add_argument("--samples", type=int, default=20, help="sampled continuations per branch step")
    t.add_argument("--stride", type=int, default=5, help="steps between branch points")
    t.add_argument("--out", type=Path, default=Path("docs/results/greedy"))
    s = sub.add_parser("seeds", help="per seed of a batch: training return, sampled and greedy success")
    s.add_argument("batch", type=Path, help="a seed batch's run dir (holding seed<k>/)")
    s.add_argument("--tracking-uri", required=True, help="the MLflow store the batch logged to")
    s.add_argument("--episodes", type=int, default=20, help="sampled episodes on Task I per seed")
    s.add_argument("--out", type=Path, required=True, help="the CSV to write")
    s.add_argument("--perturbed", action="store_true", help="also from perturbed starts (Task I)")
    args = parser.parse_args(argv)
    if args.command == "seeds":
        rows = seed_table(args.batch, args.tracking_uri, args.episodes, args.perturbed)
        print(f"{len(rows)} seeds in {write_seed_table(rows, args.out)}")
        for row in rows:
            print(row)
        return
    from magaisil.plotting import save_figure
    from magaisil.plotting.greedy import plot_greedy_trace

    trace = trace_greedy(args.checkpoint, args.task, samples=args.samples, stride=args.stride)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"trace_{args.task}.json").write_text(json.dumps(trace.summary(), indent=1))
    save_figure(plot_greedy_trace(trace), args.out / f"greedy_{args.task}.png")
    print(
        f"{args.task}: greedy {trace.greedy_end} after {trace.steps} steps; sampled success "
        f"{trace.sampled_success:.0%}; follower's argmax below 50 % first at step {trace.parting_step()}; "
        f"unrecoverable from step {trace.unrecoverable_step()}; figure and trace in {args.out}"
    )


if __name__ == "__main__":
    main()
