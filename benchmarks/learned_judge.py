"""Which model of the trainer's answers the learned judge uses, measured (``--episodes 160
--repeats 5``: 201 s on a loaded 2-core machine, most of it recording the episodes)::

    OMP_NUM_THREADS=1 PYTHONPATH=. python benchmarks/learned_judge.py [--episodes 240] [--repeats 10]

Task I episodes of the scripted experts (optimal, sub-optimal, sub-optimal-safe; DART exploration 0.03 and
0.08), their completed runs only (the desk rejects failed ones unseen), each agent an offer labelled by the
rational simulated trainer against the shipped sub-optimal demonstrations' mean return (Task I: leader
152.9, follower 141.0). The labels stream in in random order; after n answers per group each model is scored
on the held-out offers: accuracy, and at the confidence threshold the share it would decide (coverage) and
the accuracy of those decisions (what it gets wrong on its own). Models: the learned judge's logistic
ensemble on the plotted series' summaries (5 members, and 1), a 2-layer MLP ensemble on the same features
(torch, 16 hidden, 200 Adam steps per refit), and the logistic ensemble on the wall and gap summaries only.
Prints one table and the milliseconds per answer learnt.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
import torch

from magaisil.data.episode import AgentTrajectory
from magaisil.data.record import record_episodes
from magaisil.envs.experts import load_expert_config
from magaisil.judges.features import FEATURES, summarize
from magaisil.judges.learned import GroupModel, LearnedConfig

REFERENCE = {"leader": 152.9, "follower": 141.0}  # datasets/task1_suboptimal_episodes.npz mean returns
EXPERTS = (("optimal", 0.03), ("suboptimal", 0.03), ("suboptimal_safe", 0.03), ("suboptimal_safe", 0.08))
WALL_GAP = [i for i, f in enumerate(FEATURES) if f.startswith(("wall", "gap"))]


def offers(episodes: int) -> list[tuple[AgentTrajectory, bool]]:
    out = []
    for k, (name, eps) in enumerate(EXPERTS):
        expert = dataclasses.replace(load_expert_config(name), exploration_epsilon=eps)
        runs, _ = record_episodes("task1", expert, episodes // len(EXPERTS), num_envs=16, seed=10 + k)
        for ep in runs:
            if ep.success:
                out += [(t, t.eval_return > REFERENCE[t.group]) for t in ep.agents.values()]
    return out


class MLPEnsemble:
    """The measured alternative: members of Linear-Tanh-Linear on standardised features, bootstrap rows."""

    def __init__(self, members: int, seed: int) -> None:
        self.members, self.seed = members, seed

    def fit(self, x: np.ndarray, y: np.ndarray, rng: np.random.Generator) -> None:
        self.mean, self.scale = x.mean(0), np.where(x.std(0) > 1e-9, x.std(0), 1.0)
        xt = torch.tensor((x - self.mean) / self.scale, dtype=torch.float32)
        yt = torch.tensor(y, dtype=torch.float32)
        self.nets = []
        for m in range(self.members):
            torch.manual_seed(self.seed + m)
            net = torch.nn.Sequential(
                torch.nn.Linear(x.shape[1], 16), torch.nn.Tanh(), torch.nn.Linear(16, 1)
            )
            opt = torch.optim.Adam(net.parameters(), lr=1e-2, weight_decay=1e-3)
            w = torch.tensor(rng.poisson(1.0, len(y)), dtype=torch.float32)
            for _ in range(200):
                opt.zero_grad()
                loss = torch.nn.functional.binary_cross_entropy_with_logits(net(xt)[:, 0], yt, weight=w)
                loss.backward()
                opt.step()
            self.nets.append(net)

    def members_p(self, x: np.ndarray) -> np.ndarray:
        xt = torch.tensor((x - self.mean) / self.scale, dtype=torch.float32)
        with torch.no_grad():
            return np.stack([torch.sigmoid(n(xt)[:, 0]).numpy() for n in self.nets], axis=1)


def score(p: np.ndarray, y: np.ndarray, threshold: float) -> tuple[float, float, float]:
    mean = p.mean(1)
    sure = ((mean >= threshold) & (p.min(1) >= 0.5)) | ((mean <= 1 - threshold) & (p.max(1) < 0.5))
    acc = float(np.mean((mean >= 0.5) == y))
    cover = float(sure.mean())
    sure_acc = float(np.mean((mean[sure] >= 0.5) == y[sure])) if sure.any() else float("nan")
    return acc, cover, sure_acc


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=240)
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    data = offers(args.episodes)
    print(
        f"{len(data)} offers from completed episodes in {time.perf_counter() - t0:.0f} s; accept rate "
        + ", ".join(f"{g} {np.mean([y for t, y in data if t.group == g]):.2f}" for g in REFERENCE)
    )
    cfg = LearnedConfig(enabled=True, window=None)
    models = {
        "logistic x5 (chosen)": ("logistic", 5, slice(None)),
        "logistic x1": ("logistic", 1, slice(None)),
        "MLP x5": ("mlp", 5, slice(None)),
        "logistic x5, wall+gap only": ("logistic", 5, WALL_GAP),
    }
    sizes = (20, 50, 100)
    table: dict[tuple[str, int], list[tuple[float, float, float]]] = {}
    learn_ms: list[float] = []
    for r in range(args.repeats):
        rng = np.random.default_rng(r)
        for group in REFERENCE:
            rows = [(summarize(t), y) for t, y in data if t.group == group]
            order = rng.permutation(len(rows))
            x = np.stack([rows[i][0] for i in order])
            y = np.array([rows[i][1] for i in order], dtype=np.float64)
            test_x, test_y = x[-len(x) // 3 :], y[-len(y) // 3 :].astype(bool)
            for name, (kind, members, cols) in models.items():
                for n in sizes:
                    if kind == "logistic":
                        m = GroupModel(dataclasses.replace(cfg, ensemble=members))
                        m.x, m.y = x[:n][:, cols], y[:n]
                        m.weights = rng.poisson(1.0, (n, members)).astype(np.float64)
                        t1 = time.perf_counter()
                        m.fit()
                        learn_ms.append(1e3 * (time.perf_counter() - t1)) if members == 5 else None
                        p = m.members(test_x[:, cols])
                    else:
                        mlp = MLPEnsemble(members, seed=r)
                        mlp.fit(x[:n], y[:n], rng)
                        p = mlp.members_p(test_x)
                    table.setdefault((name, n), []).append(score(p, test_y, cfg.threshold))
    print(f"\nheld-out, mean over {args.repeats} shuffles x 2 groups; threshold {cfg.threshold}")
    print(f"{'model':30s} {'answers':>7s} {'accuracy':>8s} {'decides':>8s} {'its acc.':>8s}")
    for (name, n), values in table.items():
        acc, cover, sure = np.nanmean(np.array(values), axis=0)
        print(f"{name:30s} {n:7d} {acc:8.3f} {cover:8.3f} {sure:8.3f}")
    print(f"\nlogistic x5 refit per answer: {np.median(learn_ms):.2f} ms median, {np.max(learn_ms):.2f} max")
    print(f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
