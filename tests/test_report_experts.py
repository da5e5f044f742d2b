"""magaisil.report.experts: the expert study's table and discriminator table on runs whose numbers are
known (the expert's own success is measured by running it, 200 episodes: given here instead), and when
the section appears. Claims 1-3 with another expert: tests/test_report_verdicts.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from report_fixtures import AGENTS, PNG, synthetic

from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.envs.core import END_REASONS
from magaisil.report import Job, Run
from magaisil.report import experts as study
from magaisil.report.labels import SIL, SIL_SUB, title

EPISODES = 150  # per seed: the first 50 collide (reward 0), the last 100 end 3 successes to 1 timeout


def greedy_episode() -> Episode:
    """Four steps; the leader earns 1.5 a step, the follower -0.5."""
    agents = {}
    for name, reward in zip(AGENTS, (1.5, -0.5)):
        agents[name] = AgentTrajectory(
            agent=name,
            group=name.split("_")[0],
            observations=np.zeros((4, 1), np.float32),
            actions=np.zeros(4, np.int64),
            eval_rewards=np.full(4, reward, np.float32),
            positions=np.zeros((5, 2), np.float32),
            headings=np.zeros(5, np.float32),
            wall_distance=np.zeros(4, np.float32),
        )
    return Episode(0, "task1", "success", True, agents)


def run(label: str, seed: int, disc: dict[str, np.ndarray]) -> Run:
    late = np.array([END_REASONS.index("success")] * 3 + [END_REASONS.index("truncated")])
    ends = np.concatenate([np.full(50, END_REASONS.index("collision")), np.tile(late, 25)]).astype(float)
    success = (ends == END_REASONS.index("success")).astype(float)
    curve = np.where(success == 1.0, 200.0, 0.0)  # completed episodes return 200
    return Run(
        job=Job(overrides=(), job_dir=Path("."), algo=label.split("-")[0], seed=seed, label=label),
        run_id=f"{label}{seed}",
        curves={a: curve.copy() for a in AGENTS},
        success=success,
        end_reasons=ends,
        wall_s=1.0,
        start_ms=0,
        end_ms=1,
        evals={"task1": [greedy_episode()]},
        disc=disc,
    )


def d_series() -> dict[str, np.ndarray]:
    """D on demos: 0.1 for 50 episodes, then 0.8 (NaN where no update ran); on the agent's pairs 0.3."""
    d_expert = np.concatenate([np.full(50, 0.1), np.full(100, 0.8)])
    d_expert[60:70] = np.nan  # a mean over the last 100 values there are, not the last 100 episodes
    d_expert = np.concatenate([d_expert, [np.nan] * 5])
    return {"d_expert_leader": d_expert, "d_agent_leader": np.full(EPISODES, 0.3)}


def test_the_expert_table_sets_each_row_beside_its_expert(monkeypatch: pytest.MonkeyPatch) -> None:
    facts = {
        "success": 0.62,
        "return_leader": 150.04,
        "return_follower": 140.0,
        "per_step_leader": 1.25,
        "per_step_follower": 0.5,
    }
    monkeypatch.setattr(study, "expert_facts", lambda demos: facts)
    runs = [run(SIL, s, {}) for s in (0, 1)]
    rows = [synthetic(SIL, [150.0, 150.0], [140.0, 140.0], train=([120.0] * 2, [130.0] * 2))]
    header, rule, line = study.table(runs, rows, ["suboptimal"])
    assert header.startswith("| Expert | expert success |") and rule.count("---") == 12
    assert line.strip("| ").split(" | ") == [
        "sub-optimal",
        "62%",
        "150.0 / 140.0",
        "1.250 / 0.500",
        title(SIL),
        "100%",  # the row's greedy success
        "150.0 / 140.0",  # greedy returns
        "1.500 / -0.500",  # greedy reward per step: 6 / 4 and -2 / 4
        "120.0 / 130.0",  # training returns
        "75%",  # the last 100 training episodes: 3 of every 4 succeed
        "200.0 / 200.0",  # the completed ones' return
        "success 150, truncated 50",  # over both seeds' last 100
    ]


def test_the_discriminator_table_averages_each_seeds_last_values(tmp_path: Path) -> None:
    runs = [run(SIL, s, d_series()) for s in (0, 1)] + [run(SIL_SUB, 0, {})]
    lines = study.disc_table(runs, [SIL, SIL_SUB])
    cells = {tuple(c[:2]): c[2:] for c in (line.strip("| ").split(" | ") for line in lines[2:])}
    # the last 100 values of d_expert: 10 of 0.1 and 90 of 0.8, so 0.73 per seed
    assert cells[(title(SIL), "leader")] == ["0.73 [0.73, 0.73]", "0.30 [0.30, 0.30]", "n/a", "n/a"]
    assert cells[(title(SIL), "follower")] == ["n/a"] * 4
    assert cells[(title(SIL_SUB), "leader")] == ["n/a"] * 4  # a row whose runs logged no diagnostics
    path = study.disc_figure(runs, [SIL, SIL_SUB], tmp_path)
    assert path == tmp_path / "discriminator.png" and path.read_bytes()[:8] == PNG
    assert study.disc_figure(runs[2:], [SIL_SUB], tmp_path / "none") is None


def test_the_section_needs_two_sub_optimal_experts(tmp_path: Path) -> None:
    rows = [synthetic(SIL, [1.0, 2.0], [1.0, 2.0]), synthetic(SIL_SUB, [1.0, 2.0], [1.0, 2.0])]
    assert study.experts_in([r.label for r in rows]) == []
    assert study.section([], rows, {}, tmp_path) == []
    assert study.experts_in(["magail-suboptimal_safe", SIL]) == ["suboptimal", "suboptimal_safe"]
