"""The paper's report (magaisil/report/) on a tiny sweep trained for real through the CLI.

The sweep is conf/experiment/paper.yaml cut down to two of its pairs (MAGAISIL-suboptimal, MAGAIL-optimal),
two seeds and six episodes, with the basic launcher; it runs with the working directory in a temporary
folder so its MLflow store and artifacts stay out of the repository.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from mlflow.tracking import MlflowClient
from omegaconf import OmegaConf

from magaisil.envs.core import END_REASONS
from magaisil.report import (
    ORDER,
    Job,
    Row,
    Run,
    Verdict,
    claims,
    contributions,
    demo_levels,
    difference,
    find_jobs,
    first_reached,
    job_from_dir,
    load_runs,
    main,
    planned_overrides,
    report,
    stack_curves,
    summarize,
    title,
)
from magaisil.report.figures import write_learning_curves
from magaisil.report.labels import (
    BC_ASSIST,
    FILTERED_BC,
    NOISE,
    SIL,
    SIL_OPT,
    SIL_SUB,
    TITLES,
    curve_figures,
)
from magaisil.train import CONF_DIR
from magaisil.training.checkpoint import load_checkpoint

REPO = Path(CONF_DIR).parent
PNG = b"\x89PNG\r\n\x1a\n"
TINY = [
    "episodes=6",
    "num_envs=2",
    "rollout_steps=24",
    "algo.bc_warmstart_steps=10",
    "algo.bc_batch_size=64",
    "plot_every=0",
    "task.goal=[40.0,0.0]",
    "algo.discriminator.batch_size=64",
]
PAIRS = ("magaisil_suboptimal", "magail_optimal")
TASK_FIGURES = (
    "trajectories.png",
    "wall_distance_leader_0.png",
    "wall_distance_follower_0.png",
    "leader_distance_follower_0.png",
    "heading_deviation_follower_0.png",
)
ROW = re.compile(r"^\| [^|]+ \| `([\w.-]+)` \| (Task I|Task II|Task III) \| (\d+) \|", re.M)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The preset as `make experiment` runs it (no --multirun: the preset sets hydra.mode), made tiny."""
    root = tmp_path_factory.mktemp("paper")
    cmd = [
        sys.executable,
        "-m",
        "magaisil.train",
        "+experiment=paper",
        "hydra/launcher=basic",
        f"+combo={','.join(PAIRS)}",
        "seeds=[0,1]",
        *TINY,
        f"mlflow.tracking_uri=sqlite:///{root}/mlflow.db",
        f"hydra.sweep.dir={root}/sweep",
    ]
    proc = subprocess.run(
        cmd,
        cwd=root,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    return root


@pytest.fixture(scope="module")
def report_md(sweep: Path) -> Path:
    path = main([str(sweep / "sweep"), "--eval-episodes", "1", "--out", str(sweep / "report")])
    assert path == sweep / "report" / "report.md"
    return path


def test_paper_preset_is_twelve_rows_of_ten_seeds(tmp_path: Path) -> None:
    """The sweep Hydra would expand from the preset, each job composed: 12 jobs, the rows of issue 9, each
    a batch of 10 seeds (issue 14)."""
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("train", overrides=["+experiment=paper"], return_hydra_config=True)
        OmegaConf.save(cfg, tmp_path / "multirun.yaml")
        jobs = [compose("train", overrides=list(o)) for o in planned_overrides(tmp_path)]
        full = compose("train", overrides=["+experiment=paper_full"], return_hydra_config=True)
    assert cfg.hydra.launcher.n_jobs == 2 and cfg.hydra.sweep.dir == "outputs/sweeps/paper"
    rows = {
        "magaisil-suboptimal": ("magaisil", "suboptimal"),
        "magail-suboptimal": ("magail", "suboptimal"),
        "magail-optimal": ("magail", "optimal"),
        "magaisil_bc_assist-suboptimal": ("magaisil", "suboptimal"),
        "magaisil_bc_warmstart-suboptimal": ("magaisil", "suboptimal"),
        "filtered_bc-suboptimal": ("filtered_bc", "suboptimal"),
        "gasil-suboptimal": ("gasil", "suboptimal"),
        "bc-suboptimal": ("bc", "suboptimal"),
        "ippo-suboptimal": ("ippo", "suboptimal"),
        "magaisil-suboptimal-eps0.1": ("magaisil", "suboptimal"),
        "magaisil-suboptimal-eps0.25": ("magaisil", "suboptimal"),
        "magaisil-suboptimal-stochastic": ("magaisil", "suboptimal"),
    }
    assert sorted((j.label, j.algo.name, j.demos.name, tuple(j.seeds)) for j in jobs) == sorted(
        (label, a, d, tuple(range(10))) for label, (a, d) in rows.items()
    )
    assert OmegaConf.to_container(cfg.hydra.sweep, resolve=False)["subdir"] == "${task.name}/${label}"
    assert set(rows) <= set(TITLES)  # every row of the experiment has a title in the report
    assert {(j.episodes, j.torch_threads, j.task.name, j.mlflow.experiment) for j in jobs} == {
        (1000, 1, "task1", "paper-task1")
    }
    faithful = [j for j in jobs if j.label in ("magaisil-suboptimal", "magail-optimal", "magail-suboptimal")]
    assert {(j.algo.bc_warmstart_steps, j.algo.bc_on_swap_steps) for j in faithful} == {(0, 0)}
    assert {j.trainer.epsilon for j in jobs if j.label == "magaisil-suboptimal-eps0.25"} == {0.25}
    assert (full.episodes, full.mlflow.experiment, full.hydra.sweep.dir) == (
        1500,
        "paper-task1-full",
        "outputs/sweeps/paper_full",
    )


def test_summaries_are_rliables_bootstrap_estimates() -> None:
    """Mean and IQM with rliable's stratified-bootstrap 95 % intervals (the reference implementation, same
    seeded resampling); an outlying seed moves the mean, not the IQM."""
    from rliable import library, metrics

    from magaisil.report.robust import REPS, SEED

    values = [float(v) for v in range(1, 10)] + [1000.0]
    s = summarize(values)
    assert (s.mean, s.n) == (104.5, 10)
    assert s.iqm.point == pytest.approx(5.5)  # 25 % trimmed mean of 1..9, 1000: the middle 3..8
    np.random.seed(SEED)  # arch draws from NumPy's global generator too (robust seeds it the same way)
    point, ci = library.get_interval_estimates(
        {"x": np.asarray(values)[:, None]},
        lambda x: np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)]),
        reps=REPS,
        random_state=np.random.RandomState(SEED),
    )
    assert (s.iqm.low, s.low) == pytest.approx(tuple(ci["x"][0]))
    assert (s.iqm.high, s.high) == pytest.approx(tuple(ci["x"][1]))
    assert s.low < s.mean < s.high and s.iqm.low <= 5.5 <= s.iqm.high < s.high
    one = summarize([148.7])
    assert (one.mean, one.half, one.n, one.iqm.point) == (148.7, 0.0, 1, 148.7)
    assert summarize([float("nan")]).n == 0


def test_probability_of_improvement_on_known_rows() -> None:
    """Every seed of a beats every seed of b: P = 1 with a degenerate interval; identical rows: 0.5."""
    from magaisil.report.robust import probability_of_improvement

    better = probability_of_improvement([10.0, 11.0, 12.0, 13.0], [1.0, 2.0, 3.0, 4.0])
    assert (better.point, better.low, better.high, better.n) == (1.0, 1.0, 1.0, 4)
    same = probability_of_improvement([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    assert same.point == pytest.approx(0.5) and same.low < 0.5 < same.high


def test_stacked_curves_pad_or_cut_at_the_shortest_seed() -> None:
    """Seeds run slightly different episode counts; the figures stop where the shortest seed stops."""
    curves = [np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0])]
    np.testing.assert_array_equal(stack_curves(curves), [[1.0, 2.0, 3.0], [4.0, 5.0, np.nan]])
    np.testing.assert_array_equal(stack_curves(curves, shortest=True), [[1.0, 2.0], [4.0, 5.0]])


def test_first_reached_reads_the_50_episode_training_mean() -> None:
    """The 50-episode moving average of 0, 10, 20, ... at episode k <= 50 is 5 (k - 1): 50 at k = 11."""
    curves = np.array([np.arange(80) * 10.0, np.arange(80) * 10.0])
    assert first_reached(curves, 50.0) == 11
    # Past the window the mean trails: 10 (k - 1) - 245 at k > 50, so 600 is first reached at k = 86.
    assert first_reached(np.arange(100) * 10.0, 600.0) == 86
    assert first_reached(curves, 1e9) is None


def test_report_writes_every_figure_and_row(sweep: Path, report_md: Path) -> None:
    out = report_md.parent
    figures = [out / f"learning_curve_paper_{g}.png" for g in ("leader", "follower")]
    figures += [out / t / f for t in ("task1", "task2", "task3") for f in TASK_FIGURES]
    for path in figures:
        assert path.read_bytes()[:8] == PNG, path
    text = report_md.read_text()
    rows = ROW.findall(text)
    assert sorted(rows) == sorted(
        (a, t, "2")
        for a in ("magaisil-suboptimal", "magail-optimal")
        for t in ("Task I", "Task II", "Task III")
    )
    assert "| MAGAISIL, sub-optimal demos | `magaisil-suboptimal` | Task I | 2 |" in text
    claims = [line for line in text.splitlines() if line.startswith("- **Claim")]
    assert [c[: len("- **Claim 1")] for c in claims] == [f"- **Claim {i}" for i in (1, 2, 3, 4, 5)]
    for i in (0, 1, 3, 4):
        # two seeds: halves of one seed each, so a yes or no cannot be replicated (report/replication.py)
        verdict = r"Verdict: \*\*(yes \(unreplicated\)|no \(unreplicated\)|inconclusive)\*\*\.$"
        assert re.search(verdict, claims[i]), claims[i]
    assert "no evaluated run of MAGAIL, sub-optimal demos on Task I. Verdict: **not judged**." in claims[2]
    additions = text.split("## What each addition contributes (Task I)")[1].split("##")[0]
    assert additions.count("Verdict: **not judged**") == 7  # no ablation row in this sweep
    assert "## Missing runs\n\nNone." in text
    for path in figures:
        assert f"({path.relative_to(out).as_posix()})" in text
    levels = demo_levels("task1")
    for demos in ("optimal", "suboptimal"):
        assert f"| {demos} | {levels[demos]['leader']:.1f} | {levels[demos]['follower']:.1f} |" in text


def test_curves_are_read_back_from_mlflow(sweep: Path, tmp_path: Path) -> None:
    """The report's learning curves equal each run's own history in its checkpoint, episode by episode."""
    runs, missing = load_runs(find_jobs(sweep / "sweep"), tmp_path)
    assert missing == [] and len(runs) == 4
    for run in runs:
        assert run.checkpoint_source == "artifact"
        assert run.job.run_dir == run.job.job_dir.resolve() / f"seed{run.job.seed}"  # a batch's seed
        history = load_checkpoint(run.checkpoint)["history"]
        for agent in ("leader_0", "follower_0"):
            np.testing.assert_allclose(run.curves[agent], history[f"eval_return/{agent}"], rtol=1e-6)
        assert len(run.curves["leader_0"]) >= 6 and run.wall_s > 0
        # each episode's end, read from the named counts (end.<reason>), sums to the checkpoint's counts
        ends = load_checkpoint(run.checkpoint)["end_reasons"]
        assert not np.isnan(run.end_reasons).any()
        codes = run.end_reasons.astype(int).tolist()
        assert len(codes) == len(run.curves["leader_0"])
        assert {r: codes.count(END_REASONS.index(r)) for r in ends} == ends
        # the discriminator's series by the episodes finished at each batch: the last batch's is all of them
        assert run.disc and all(s.size == len(codes) + 1 for s in run.disc.values())


def test_a_missing_or_unfinished_run_is_reported(sweep: Path, tmp_path: Path) -> None:
    """A deleted run and a FAILED one are listed as missing, and the table counts only the seeds left.

    Task I only (the full report's path, with fewer evaluations): the other tasks add nothing here.
    """
    shutil.copy(sweep / "mlflow.db", tmp_path / "mlflow.db")
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    client = MlflowClient(uri)
    exp = client.get_experiment_by_name("paper-task1")
    by_dir = {r.data.tags["run_dir"]: r.info.run_id for r in client.search_runs([exp.experiment_id])}
    deleted = sweep / "sweep" / "task1" / "magail-optimal" / "seed1"
    failed = sweep / "sweep" / "task1" / "magaisil-suboptimal" / "seed0"
    client.delete_run(by_dir[str(deleted.resolve())])
    client.set_terminated(by_dir[str(failed.resolve())], "FAILED")
    text = report(
        sweep / "sweep", tmp_path / "report", eval_episodes=1, tracking_uri=uri, tasks=("task1",)
    ).read_text()
    section = text.split("## Missing runs")[1].split("##")[0]
    assert re.search(r"- magail-optimal seed 1 \(.*seed1\): no MLflow run tagged run_dir=", section)
    assert re.search(
        r"- magaisil-suboptimal seed 0 \(.*seed0\): MLflow run \w+ is FAILED, not FINISHED", section
    )
    assert "2 finished runs, 2 missing" in text
    assert sorted(ROW.findall(text)) == [
        ("magail-optimal", "Task I", "1"),
        ("magaisil-suboptimal", "Task I", "1"),
    ]


def test_a_job_that_never_started_is_listed(sweep: Path, tmp_path: Path) -> None:
    """multirun.yaml plans 2 jobs of 2 seeds; with one job directory gone, that job is missing, not
    forgotten (the other job's two seeds are its runs)."""
    copy = tmp_path / "sweep"
    shutil.copytree(sweep / "sweep", copy, ignore=shutil.ignore_patterns("*.pt"))
    shutil.rmtree(copy / "task1" / "magail-optimal")
    jobs = find_jobs(copy)
    assert len(jobs) == 3 and sorted(j.seed for j in jobs if j.job_dir) == [0, 1]
    gone = [j for j in jobs if j.job_dir is None]
    assert len(gone) == 1 and {"+combo=magail_optimal", "seeds=[0,1]"} <= set(gone[0].overrides)
    runs, missing = load_runs(gone, tmp_path / "ckpt")
    assert runs == [] and missing[0].reason == "never started: no job directory in the sweep"


def test_relative_run_dir_and_store_resolve_against_the_jobs_cwd(tmp_path: Path) -> None:
    """A job of a plain sweep (default run_dir, relative sqlite store) is keyed as its Trainer tagged it."""
    hydra_dir = tmp_path / "job" / ".hydra"
    hydra_dir.mkdir(parents=True)
    OmegaConf.save(
        OmegaConf.create(
            {
                "task": {"name": "task1"},
                "algo": {"name": "bc"},
                "demos": {"name": "suboptimal"},
                "seed": 3,
                "run_dir": "outputs/runs/${task.name}/${algo.name}-${demos.name}/seed${seed}",
                "mlflow": {"tracking_uri": "sqlite:///outputs/mlflow.db", "experiment": None},
            }
        ),
        hydra_dir / "config.yaml",
    )
    cwd = tmp_path / "cwd"
    OmegaConf.save(
        OmegaConf.create({"hydra": {"runtime": {"cwd": str(cwd), "output_dir": str(tmp_path / "job")}}}),
        hydra_dir / "hydra.yaml",
    )
    OmegaConf.save(OmegaConf.create(["algo=bc", "seed=3"]), hydra_dir / "overrides.yaml")
    job = job_from_dir(tmp_path / "job")
    assert job.run_dir == (cwd / "outputs/runs/task1/bc-suboptimal/seed3").resolve()
    assert job.tracking_uri == f"sqlite:///{(cwd / 'outputs/mlflow.db').resolve()}"
    assert (job.experiment, job.key, job.seed) == ("task1", "bc-suboptimal", 3)
    assert job.overrides == ("algo=bc", "seed=3")
    # A job with the config's label is grouped by it (the default label is <algo>-<demos> as above).
    cfg = OmegaConf.load(hydra_dir / "config.yaml")
    cfg.label = "${algo.name}-${demos.name}-eps0.1"
    OmegaConf.save(cfg, hydra_dir / "config.yaml")
    assert job_from_dir(tmp_path / "job").key == "bc-suboptimal-eps0.1"


# ------------------------------------------------------------------------------ verdicts on synthetic rows

AGENTS = ("leader_0", "follower_0")
LEVELS = {"optimal": {"leader": 200.0, "follower": 180.0}, "suboptimal": {"leader": 150.0, "follower": 140.0}}
GOOD_OPT = ([200.0, 201.0, 199.0], [180.0, 181.0, 179.0])  # MAGAIL-optimal at the optimal demos' level


def synthetic(
    label: str,
    leader: list[float],
    follower: list[float],
    *,
    task: str = "task1",
    train: tuple[list[float], list[float]] | None = None,
    success: float = 1.0,
) -> Row:
    """A row with these per-seed greedy returns; training returns (and flat 60-episode curves) alike."""
    greedy = dict(zip(AGENTS, (leader, follower)))
    trained = dict(zip(AGENTS, train)) if train is not None else greedy
    return Row(
        label=label,
        task=task,
        seeds=len(leader),
        returns={a: summarize(v) for a, v in greedy.items()},
        success_rate=success,
        episodes=len(leader),
        final={a: summarize(v) for a, v in trained.items()},
        curves={a: np.repeat(np.asarray(v)[:, None], 60, axis=1) for a, v in trained.items()},
    )


@pytest.fixture(autouse=True)
def percentile_intervals(monkeypatch: pytest.MonkeyPatch) -> None:
    """These tests pin rliable's percentile-bootstrap interval of the mean (conf/report/statistics.yaml's
    option; the report's default is Student's t, tested in tests/test_report_coverage.py)."""
    from magaisil.report import robust

    monkeypatch.setattr(robust, "MEAN_INTERVAL", "percentile")


def verdict_of(rows: list[Row], number: int) -> Verdict:
    return claims(rows, LEVELS)[number - 1]


def test_difference_is_rliables_bootstrap_interval() -> None:
    """The interval of mean(a) - scale * mean(b) is rliable's stratified bootstrap over both rows' seeds."""
    from rliable import library

    from magaisil.report.robust import REPS, SEED

    a, b = [1.0, 2.0, 3.0, 5.0], [0.0, 0.5, 1.0, 0.25]
    for scale in (1.0, 0.95):
        d = difference(summarize(a), summarize(b), scale)
        np.random.seed(SEED)
        _, ci = library.get_interval_estimates(
            {"d": (np.asarray(a)[:, None], np.asarray(b)[:, None])},
            lambda u, v, scale=scale: np.array([u.mean() - scale * v.mean()]),
            reps=REPS,
            random_state=np.random.RandomState(SEED),
        )
        assert d.mean == pytest.approx(np.mean(a) - scale * np.mean(b))
        assert (d.low, d.high) == pytest.approx((ci["d"][0][0], ci["d"][1][0]))
        assert d.low < d.mean < d.high
    one = difference(summarize([4.0]), summarize([1.0]))
    assert (one.mean, one.low, one.high) == (3.0, 3.0, 3.0)


def test_claim_1_surpassing_the_suboptimal_demos() -> None:
    """Every interval above 150 / 140: yes; one below: no; one straddling the level: inconclusive."""
    above = synthetic(SIL, [160.0, 161.0, 162.0], [150.0, 151.0, 152.0])
    v = verdict_of([above], 1)
    assert v.verdict == "yes" and "leader_0: greedy 161.0 [160.0, 162.0] -> yes" in v.line()
    assert "Rule: yes when every 95 % stratified-bootstrap interval" in v.line() and "demos 3." in v.line()
    assert "vs the sub-optimal demos' 150.0 (training mean reaches it after 1 episode)" in v.line()
    late = synthetic(SIL, [160.0, 161.0, 162.0], [150.0, 151.0, 152.0])
    late.curves = {a: np.tile(np.arange(100.0) * 2, (3, 1)) for a in AGENTS}
    # 50-episode mean of 0, 2, 4, ...: 2 (k - 1) - 49 past episode 50, first >= 150 at k = 101 (never here).
    assert "reaches it never" in verdict_of([late], 1).line()
    below = synthetic(SIL, [120.0, 121.0, 122.0], [150.0, 151.0, 152.0])
    assert verdict_of([below], 1).verdict == "no"
    # A greedy policy above the level does not make the claim when the training return stays below it.
    train_below = synthetic(
        SIL, [160.0, 161.0, 162.0], [150.0, 151.0, 152.0], train=([120.0] * 3, [150.0] * 3)
    )
    v = verdict_of([train_below], 1)
    assert v.verdict == "no" and "training 120.0 [120.0, 120.0] -> no" in v.line()
    straddles = synthetic(SIL, [140.0, 160.0, 150.0], [150.0, 151.0, 152.0])
    assert verdict_of([straddles], 1).verdict == "inconclusive"
    v = verdict_of([synthetic(SIL_OPT, *GOOD_OPT)], 1)
    assert v.verdict == "not judged" and "MAGAISIL, sub-optimal demos on Task I" in v.line()


def test_claim_2_reaching_95_percent_of_magail_optimal() -> None:
    """95 % of 200 / 180 is 190 / 171: the bootstrap interval of (MAGAISIL - 0.95 MAGAIL-opt) against 0."""
    opt = synthetic(SIL_OPT, *GOOD_OPT)
    close = synthetic(SIL, [195.0, 196.0, 194.0], [176.0, 175.0, 177.0])
    v = verdict_of([close, opt], 2)
    assert v.verdict == "yes" and "leader_0 greedy: 195.0 ± 1.0 minus 95% of 200.0 ± 1.0 = 5.0" in v.line()
    assert verdict_of([synthetic(SIL, [160.0, 161.0, 159.0], [176.0, 175.0, 177.0]), opt], 2).verdict == "no"
    wide = synthetic(SIL, [180.0, 200.0, 190.0], [176.0, 175.0, 177.0])
    assert verdict_of([wide, opt], 2).verdict == "inconclusive"
    assert verdict_of([close], 2).verdict == "not judged"


def test_claim_3_magail_suboptimal_stays_at_their_level() -> None:
    """At most 5 % above 150 / 140 (157.5 / 147): yes; wholly above: no; in between: inconclusive."""
    at = synthetic(SIL_SUB, [148.0, 150.0, 152.0], [138.0, 140.0, 142.0])
    v = verdict_of([at], 3)
    assert v.verdict == "yes" and "(+5%: 157.5;" in v.line()
    assert verdict_of([synthetic(SIL_SUB, [170.0, 171.0, 172.0], [138.0, 140.0, 142.0])], 3).verdict == "no"
    wide = synthetic(SIL_SUB, [140.0, 160.0, 150.0], [138.0, 140.0, 142.0])
    assert verdict_of([wide], 3).verdict == "inconclusive"
    assert verdict_of([], 3).verdict == "not judged"


def test_claim_4_magail_optimal_reaches_the_optimal_demos() -> None:
    """>= 95 % of 200 / 180 for both agents and 100 % greedy success."""
    v = verdict_of([synthetic(SIL_OPT, *GOOD_OPT)], 4)
    assert v.verdict == "yes" and "greedy success 100% of 3 -> yes" in v.line()
    v = verdict_of([synthetic(SIL_OPT, *GOOD_OPT, success=2 / 3)], 4)
    assert v.verdict == "no" and "greedy success 67% of 3 -> no" in v.line()
    assert verdict_of([synthetic(SIL_OPT, [150.0, 151.0, 152.0], GOOD_OPT[1])], 4).verdict == "no"
    straddles = synthetic(SIL_OPT, [180.0, 200.0, 190.0], GOOD_OPT[1])
    assert verdict_of([straddles], 4).verdict == "inconclusive"


def test_claim_5_transfer_to_tasks_2_and_3() -> None:
    """Success on both tasks, and each agent within 5 % of MAGAIL-optimal's return there."""

    def rows(sil: tuple[list[float], list[float]], success: float = 1.0) -> list[Row]:
        out = []
        for task in ("task2", "task3"):
            out += [
                synthetic(SIL, *sil, task=task, success=success),
                synthetic(SIL_OPT, *GOOD_OPT, task=task),
            ]
        return out

    v = verdict_of(rows(([192.0, 193.0, 194.0], [178.0, 179.0, 180.0])), 5)
    assert v.verdict == "yes" and "Task II success 100% of 3 -> yes" in v.line()
    assert verdict_of(rows(GOOD_OPT, success=0.5), 5).verdict == "no"
    assert verdict_of(rows(([150.0, 151.0, 152.0], GOOD_OPT[1])), 5).verdict == "no"  # disjoint, 25 % below
    wide = ([150.0, 200.0, 175.0], GOOD_OPT[1])  # 12.5 % below with an interval reaching 200
    assert verdict_of(rows(wide), 5).verdict == "inconclusive"
    v = verdict_of(rows(GOOD_OPT)[:3], 5)
    assert v.verdict == "not judged" and v.evidence == [
        "no evaluated run of MAGAIL, optimal demos on Task III"
    ]


def test_contributions_help_hurt_or_make_no_difference() -> None:
    """The probability of improvement of (with over without) per agent and measure decides each effect."""
    base = synthetic(SIL, [160.0, 162.0, 164.0], [150.0, 152.0, 154.0])
    better = synthetic(BC_ASSIST, [190.0, 192.0, 194.0], [170.0, 172.0, 174.0])
    worse = synthetic(NOISE[1], [120.0, 122.0, 124.0], [110.0, 112.0, 114.0])
    same = synthetic(NOISE[0], [150.0, 175.0, 162.0], [140.0, 165.0, 152.0])
    mixed = synthetic(NOISE[2], [190.0, 192.0, 194.0], [120.0, 122.0, 124.0])
    single = synthetic(FILTERED_BC, [100.0], [100.0])
    found = {v.title.split(":")[0]: v for v in contributions([base, better, worse, same, mixed, single])}
    assert found["BC assist (warm start + refresh after swaps)"].verdict == "helps"
    line = found["BC assist (warm start + refresh after swaps)"].line()
    assert "leader_0 greedy P(improvement) 1.00 [1.00, 1.00], mean difference 30.0 [" in line
    assert "Rule: probability of improvement" in line
    assert found["Trainer mistakes, epsilon 0.25 (vs the rational trainer)"].verdict == "hurts"
    assert (
        found["Trainer mistakes, epsilon 0.1 (vs the rational trainer)"].verdict == "no measurable difference"
    )
    assert found["Stochastic trainer (vs the rational trainer)"].verdict.startswith("mixed")
    assert found["BC warm start alone"].verdict == "not judged"  # the row may be absent
    assert "MAGAISIL + BC warm start on Task I" in found["BC warm start alone"].line()
    gail = found["GAIL + PPO over filtered BC"]
    assert gail.verdict == "not judged" and "an interval needs 2 each" in gail.line()


def test_every_planned_row_has_a_title_and_a_curve_figure() -> None:
    """The experiment's rows in order, each in a learning-curve figure; an unknown label appears as itself."""
    assert ORDER[:3] == (SIL, SIL_SUB, SIL_OPT) and len(ORDER) == 12 and ORDER[-3:] == NOISE
    figures = curve_figures([*ORDER, "my_algo-optimal"])
    assert set(figures) == {"paper", "ablations", "noise", "other"}
    assert {k for rows in figures.values() for k in rows} == {*ORDER, "my_algo-optimal"}
    assert figures["other"] == ["my_algo-optimal"] and title("my_algo-optimal") == "my_algo-optimal"
    assert list(curve_figures([SIL, SIL_OPT])) == ["paper"]


def test_learning_curve_figures_show_every_row(tmp_path: Path) -> None:
    """Rows of the paper, the ablations, the noise study and an unknown label: one figure each per group."""
    rng = np.random.default_rng(0)
    runs = [
        Run(
            job=Job(overrides=(), job_dir=tmp_path, algo=key.split("-")[0], seed=seed, label=key),
            run_id=f"{key}{seed}",
            curves={a: rng.normal(150.0, 5.0, 70 + seed) for a in AGENTS},
            success=np.ones(70),
            end_reasons=np.zeros(70),
            wall_s=10.0,
            start_ms=0,
            end_ms=1,
        )
        for key in (SIL, BC_ASSIST, NOISE[0], "my_algo-optimal")
        for seed in (0, 1)
    ]
    paths = write_learning_curves(runs, LEVELS, tmp_path / "out")
    names = ("paper", "ablations", "noise", "other")
    assert [p.name for p in paths] == [
        f"learning_curve_{n}_{g}.png" for n in names for g in ("leader", "follower")
    ]
    assert all(p.read_bytes()[:8] == PNG for p in paths)


def test_the_latest_sweep_is_the_default(tmp_path: Path) -> None:
    """``make report`` without SWEEP: the sweep whose multirun.yaml was written last."""
    from magaisil.report.cli import latest_sweep

    with pytest.raises(FileNotFoundError, match="no sweep under"):
        latest_sweep(tmp_path)
    for i, name in enumerate(["paper", "2026-01-02_10-00-00", "ablation"]):
        (tmp_path / name).mkdir()
        (tmp_path / name / "multirun.yaml").write_text("hydra: {}\n")
        os.utime(tmp_path / name / "multirun.yaml", ns=(10**18 + i * 10**9, 10**18 + [2, 0, 1][i] * 10**9))
    (tmp_path / "not-a-sweep").mkdir()
    assert latest_sweep(tmp_path) == tmp_path / "paper"


def test_claims_1_to_3_with_another_sub_optimal_expert() -> None:
    """Issue 14, point 5: the same rules with the rows and the level of the safe expert's demonstrations."""
    from magaisil.report.experts import experts_in
    from magaisil.report.verdicts import expert_claims

    levels = {**LEVELS, "suboptimal_safe": {"leader": 160.0, "follower": 150.0}}
    rows = [
        synthetic("magaisil-suboptimal_safe", [170.0, 171.0, 172.0], [155.0, 156.0, 157.0]),
        synthetic("magail-suboptimal_safe", [158.0, 160.0, 162.0], [148.0, 150.0, 152.0]),
        synthetic(SIL_OPT, *GOOD_OPT),
        synthetic(SIL, [155.0, 156.0, 157.0], [145.0, 146.0, 147.0]),  # the other expert's row is not read
    ]
    one, two, three = expert_claims(rows, levels, "suboptimal_safe")
    assert one.title.startswith("Claim 1: MAGAISIL from safe sub-optimal demos") and one.verdict == "yes"
    assert "vs the safe sub-optimal demos' 160.0" in one.line()
    assert two.verdict == "no"  # 171 < 0.95 x 200
    assert three.verdict == "yes" and "MAGAIL, safe sub-optimal demos 3" in three.line()
    assert expert_claims(rows[1:], levels, "suboptimal_safe")[0].verdict == "not judged"
    # The section appears only when the sweep has rows of two sub-optimal experts.
    assert experts_in([r.label for r in rows]) == ["suboptimal", "suboptimal_safe"]
    assert experts_in([SIL, SIL_SUB, SIL_OPT]) == []
