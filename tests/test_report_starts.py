"""The perturbed-start test in the report: each seed's success rate and mean return over
K seeded starts, greedy and sampled, beside the paper's single-start test; written per seed to seeds.csv
and read back; the claims read it where it ran. Synthetic runs, no policy is evaluated."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from magaisil.data.episode import AgentTrajectory, Episode
from magaisil.report.jobs import Job
from magaisil.report.labels import SIL_OPT
from magaisil.report.markdown import results_table
from magaisil.report.readme import rows_from_seed_table
from magaisil.report.rows import aggregate, starts_view, write_seed_table
from magaisil.report.runs import Run, evaluate_runs, start_settings
from magaisil.report.verdicts import claims

AGENTS = ("leader_0", "follower_0")
LEVELS = {"optimal": {"leader": 200.0, "follower": 180.0}, "suboptimal": {"leader": 150.0, "follower": 140.0}}


def episode(ret: float, success: bool) -> Episode:
    agents = {
        a: AgentTrajectory(
            agent=a,
            group="leader" if a.startswith("leader") else "follower",
            observations=np.zeros((2, 1), np.float32),
            actions=np.zeros(2, np.int64),
            eval_rewards=np.array([ret - (20.0 if a.startswith("f") else 0.0), 0.0], np.float32),
            positions=np.zeros((3, 2), np.float32),
            headings=np.zeros(3, np.float32),
            wall_distance=np.zeros(2, np.float32),
        )
        for a in AGENTS
    }
    return Episode(0, "task1", "success" if success else "heading_deviation", success, agents)


def run(seed: int, won: int, k: int = 4) -> Run:
    """MAGAIL-optimal's seed: the paper's test succeeds at 200 / 180; of k perturbed greedy starts, ``won``
    succeed (200 each) and the others fail (100 each); sampled: every start but one succeeds."""
    job = Job(overrides=(), algo="magail", demos="optimal", seed=seed, label=SIL_OPT, trainer={})
    r = Run(job, f"r{seed}", {a: np.full(60, 190.0) for a in AGENTS}, np.ones(60), np.zeros(60), 5.0, 0, 1)
    r.evals = {"task1": [episode(200.0, True)]}
    greedy = [episode(200.0, True)] * won + [episode(100.0, False)] * (k - won)
    r.starts = {
        "greedy": {"task1": greedy},
        "sampled": {"task1": [episode(200.0, True)] * (k - 1) + [episode(100.0, False)]},
    }
    return r


def test_rows_summarise_each_seeds_rate_over_its_starts_and_say_what_they_count(tmp_path: Path) -> None:
    runs = [run(0, 4), run(1, 2), run(2, 3)]
    (row,) = aggregate(runs, ("task1",))
    assert row.starts_k == 4 and row.success_rate == 1.0  # the paper's test: one start, every seed succeeds
    greedy = row.starts["greedy"]
    assert greedy["success"].values == (1.0, 0.5, 0.75) and greedy["success"].seeds == (0, 1, 2)
    assert greedy["leader_0"].values == (200.0, 150.0, 175.0) and greedy["follower_0"].mean == pytest.approx(
        155.0
    )
    assert row.starts["sampled"]["success"].values == (0.75, 0.75, 0.75)
    table = results_table([row], LEVELS)
    assert "Success, the paper's test (seeds x episodes)" in table[0]
    assert "Greedy success, perturbed starts (seeds x starts) | Sampled success" in table[0]
    cells = table[2].split(" | ")
    assert "100% of 3 (3 x 1)" in cells and "75% [75%, 75%] (3 x 4)" in cells  # sampled: 3 of 4 each
    assert "75% [13%, 100%] (3 x 4)" in cells  # greedy: 4, 2 and 3 of 4, its t interval cut at 100 %
    # every per-seed value goes to seeds.csv and comes back as the same row
    runs[0].asked, runs[0].judge = 12.0, {"learned_agreement": 0.75}
    path = write_seed_table([row], tmp_path / "seeds.csv", runs)
    text = path.read_text()
    assert "magail-optimal,task1,starts_greedy_success,,1,0.5" in text
    assert "magail-optimal,task1,starts_sampled_return,follower_0,2,155.0" in text
    assert (
        "magail-optimal,,training_success,,0,1.0" in text
        and "magail-optimal,,training_episodes,,0,60.0" in text
    )
    assert "magail-optimal,,judge_asked,,0,12.0" in text and "judge_learned_agreement,,0,0.75" in text
    (back,) = rows_from_seed_table(path, ("task1",))
    assert back.success_by_seed == {0: (1, 1), 1: (1, 1), 2: (1, 1)}  # whole counts, as they were counted
    assert back.starts_k == 4 and back.starts["greedy"]["success"].values == greedy["success"].values
    assert back.starts["greedy"]["leader_0"].values == greedy["leader_0"].values
    assert (back.success_rate, back.episodes, back.final["leader_0"].mean) == (1.0, 3, 190.0)


def test_the_claims_read_the_perturbed_starts_where_they_ran() -> None:
    """Claim 4 needs 100 % greedy success: the paper's single start gives it (every seed succeeds), the
    perturbed starts do not (75 % of 12): the claims read the starts."""
    (row,) = aggregate([run(0, 4), run(1, 2), run(2, 3)], ("task1",))
    assert claims([row], LEVELS)[3].verdict == "yes"  # the paper's test alone
    paper = [c for c in claims([row], LEVELS)[3].evidence if "success" in c]
    viewed = starts_view(row)
    assert (viewed.success_rate, viewed.episodes) == (0.75, 12) and viewed.returns["leader_0"].mean == 175.0
    judged = claims([viewed], LEVELS)[3]
    assert judged.verdict == "no" and "greedy success 75% of 12 -> no" in judged.line()
    assert paper == ["greedy success 100% of 3 -> yes"]
    assert starts_view(aggregate([run(0, 4)], ("task1",))[0]).starts_k == 4
    plain = aggregate([run(0, 4)], ("task1",))[0]
    plain.starts = {}
    assert starts_view(plain) is plain  # no perturbed test: the paper's is read


def test_evaluate_runs_runs_the_seeded_starts_greedy_and_sampled(monkeypatch: pytest.MonkeyPatch) -> None:
    """The same starts (conf/evaluate.yaml's seed and count) for every run, greedy and sampled, beside the
    paper's test; with 0 starts the paper's test alone."""
    import magaisil.evaluate

    calls = []

    def fake(checkpoint, task, *, episodes, greedy, seed=0, perturbed=False, **_):
        calls.append((checkpoint, episodes, greedy, seed, perturbed))
        return [episode(200.0, True)] * episodes

    monkeypatch.setattr(magaisil.evaluate, "evaluate_checkpoint", fake)
    k, seed = start_settings()
    assert k == 20  # conf/evaluate.yaml: K = 20 by default
    runs = [run(0, 4), run(1, 4)]
    for r in runs:
        r.checkpoint, r.starts = Path(f"c{r.job.seed}"), {}
    evaluate_runs(runs, 5, ("task1",))
    assert calls == [
        (Path("c0"), 5, True, 0, False),
        (Path("c0"), k, True, seed, True),
        (Path("c0"), k, False, seed, True),
        (Path("c1"), 5, True, 0, False),
        (Path("c1"), k, True, seed, True),
        (Path("c1"), k, False, seed, True),
    ]
    assert len(runs[1].starts["sampled"]["task1"]) == k
    calls.clear()
    evaluate_runs(runs[:1], 5, ("task1",), starts=0)
    assert calls == [(Path("c0"), 5, True, 0, False)]
