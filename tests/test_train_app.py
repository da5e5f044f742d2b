"""The train command as a user runs it: run dirs never reused by accident, a quiet console, one-line config
errors, a user's own task file through demos, train and evaluate."""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from mlflow.tracking import MlflowClient
from omegaconf import OmegaConf

from magaisil.rundir import OutputExistsError
from magaisil.train import CONF_DIR, train
from magaisil.training.checkpoint import load_checkpoint

REPO = Path(CONF_DIR).parent
TINY = [
    "num_envs=4",
    "rollout_steps=16",
    "episodes=8",
    "torch_threads=1",
    "plot_every=0",  # matplotlib is the slow part of a tiny run
    "algo.discriminator.batch_size=64",
    "algo.bc_warmstart_steps=0",
    "algo.bc_on_swap_steps=0",
]
STRAIGHT = """\
name: straight
width: 30.0
centerline: [[-60.0, 0.0], [120.0, 0.0]]
goal: [60.0, 0.0]
leader_start: {position: [18.0, 0.0], heading_deg: 0.0}
follower_start: {position: [1.0, 0.0], heading_deg: 0.0}
obstacles: []
"""
# What the quiet console must not show (torchrl's storage lines, MLflow's and alembic's store set-up).
CHATTER = (
    "[torchrl][INFO]",
    "Initialized LazyTensorStorage",
    "INFO mlflow",
    "Creating initial MLflow",
    "alembic",
)


def cli(app: str, *args: str, cwd: Path, full_error: bool = False) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    env.pop("HYDRA_FULL_ERROR", None)
    if full_error:
        env["HYDRA_FULL_ERROR"] = "1"
    return subprocess.run(
        [sys.executable, "-m", f"magaisil.{app}", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def n_runs(db: Path, experiment: str = "task1") -> int:
    c = MlflowClient(f"sqlite:///{db}")
    exp = c.get_experiment_by_name(experiment)
    return 0 if exp is None else len(c.search_runs([exp.experiment_id]))


def tiny_cli_run(root: Path) -> subprocess.CompletedProcess:
    """A tiny training run by the command line into ``root/run`` and a fresh store in ``root``, run there."""
    proc = cli(
        "train",
        *TINY,
        "task.goal=[40.0,0.0]",
        f"run_dir={root / 'run'}",
        f"mlflow.tracking_uri=sqlite:///{root}/mlflow.db",
        cwd=root,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


@pytest.fixture(scope="module")
def first(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess]:
    """One CLI run into a fresh store (so MLflow creates its tables), in its own working directory."""
    root = tmp_path_factory.mktemp("app")
    return root, tiny_cli_run(root)


def test_console_holds_no_third_party_info_lines(first) -> None:
    root, proc = first
    out = proc.stdout + proc.stderr
    assert not [line for line in out.splitlines() if any(c in line for c in CHATTER)]
    assert "FINISHED after 8 episodes" in out  # the run's own finish line stays
    assert (root / "mlartifacts").is_dir()  # artifacts went next to the store


def test_second_run_into_the_same_run_dir_refuses_and_keeps_the_first(first) -> None:
    """The same run again: resume= is the way on (with the larger budget asked for); another configuration
    into that directory is named as another run, with no resume= advice (a resume would refuse it)."""
    root, _ = first
    run = root / "run"
    before = {p: digest(p) for p in run.rglob("*") if p.is_file()}
    common = (
        *TINY,
        "task.goal=[40.0,0.0]",
        f"run_dir={run}",
        f"mlflow.tracking_uri=sqlite:///{root}/mlflow.db",
    )
    lines = {}
    for name, extra in (("same", ()), ("longer", ("episodes=12",)), ("other", ("algo.ppo.lr=0.0003",))):
        proc = cli("train", *common, *extra, cwd=root)
        assert proc.returncode == 1
        (lines[name],) = proc.stderr.strip().splitlines()
    assert lines["same"].startswith(
        f"magaisil.train: error: run_dir={run} already holds a run (checkpoint.pt, config.yaml): "
        f"resume={run} continues it; another run_dir=... or overwrite=true replaces it"
    )
    assert f"resume={run} episodes=12 continues it" in lines["longer"]
    assert lines["other"].startswith(
        f"magaisil.train: error: run_dir={run} already holds another run (algo.ppo.lr: 0.001 -> 0.0003): "
        "another run_dir=... (or label=..., for the default run dir) keeps both; overwrite=true replaces it"
    )
    assert "resume=" not in lines["other"]
    assert {p: digest(p) for p in run.rglob("*") if p.is_file()} == before  # .hydra/ and the log too
    assert n_runs(root / "mlflow.db") == 1  # refused before any MLflow run was created


def test_default_labels_and_run_dirs_name_what_makes_runs_differ() -> None:
    """The vehicle model, the demonstrations' model and the formation are in the default label and run dir
    (not a part for a default setting, so the paper's labels stay); a variant's own label gets them in
    its run dir; the presets' labels are as the committed reports name their rows."""
    from magaisil.rundir import DEFAULT_DYNAMICS, DEFAULT_FOLLOWERS

    env = OmegaConf.load(REPO / "conf" / "env" / "default.yaml")
    assert (env.dynamics.model, env.num_followers) == (DEFAULT_DYNAMICS, DEFAULT_FOLLOWERS)
    cases = {
        (): ("magaisil-suboptimal", "magaisil-suboptimal"),
        ("algo=magail", "demos=optimal"): ("magail-optimal", "magail-optimal"),
        ("env=manoeuvring",): ("magaisil-suboptimal-manoeuvring",) * 2,
        ("env=manoeuvring", "demos.dynamics=nomoto"): ("magaisil-suboptimal-manoeuvring-nomoto_demos",) * 2,
        ("env.num_followers=2",): ("magaisil-suboptimal-2followers",) * 2,
        ("+variant=bc_assist",): ("magaisil_bc_assist-suboptimal",) * 2,
        ("+variant=bc_assist", "env=manoeuvring"): (
            "magaisil_bc_assist-suboptimal",
            "magaisil_bc_assist-suboptimal-manoeuvring",
        ),
    }
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        for overrides, (label, name) in cases.items():
            cfg = compose("train", overrides=list(overrides), return_hydra_config=True)
            assert (cfg.label, cfg.run_dir) == (label, f"outputs/runs/task1/{name}/seed0"), overrides
            assert cfg.hydra.sweep.subdir == f"task1/{name}/seed0", overrides
        for preset, combo, overrides, label in (
            ("paper", "magaisil_suboptimal", (), "magaisil-suboptimal"),
            ("paper", "magaisil_suboptimal_eps01", (), "magaisil-suboptimal-eps0.1"),
            ("paper", "magaisil_bc_assist_suboptimal", (), "magaisil_bc_assist-suboptimal"),
            ("transfer", "magail_optimal", ("env=manoeuvring",), "magail-optimal-manoeuvring"),
            ("transfer", "magaisil_suboptimal", (), "magaisil-suboptimal-nomoto"),
            ("experts", "magaisil_suboptimal_safe", (), "magaisil-suboptimal_safe"),
        ):
            args = [f"+experiment={preset}", f"+combo={combo}", *overrides]
            assert compose("train", overrides=args).label == label, args


def test_a_task_file_named_as_a_shipped_task_refuses(tmp_path: Path) -> None:
    """A copy of conf/task/task1.yaml that keeps ``name: task1`` would share Task I's run dirs, demos and
    MLflow experiment: one line, before anything is made, saying which name to give it."""
    (tmp_path / "mine" / "task").mkdir(parents=True)
    text = (REPO / "conf" / "task" / "task1.yaml").read_text()
    (tmp_path / "mine" / "task" / "my_task.yaml").write_text(text.replace("goal: [240.0", "goal: [200.0"))
    for flags, sweep in (((), ()), (("--multirun",), ("seed=0,1",))):
        proc = cli(
            "train", *flags, "--config-dir", str(tmp_path / "mine"), "task=my_task", *sweep, cwd=tmp_path
        )
        assert proc.returncode == 1
        assert (
            proc.stderr.strip()
            .splitlines()[-1]
            .startswith(
                "magaisil.train: error: task=my_task: its file says name: task1, the name of "
                "conf/task/task1.yaml"
            )
        )
        assert "set name: my_task in it" in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]


def compose_train(root: Path, *overrides: str):
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        return compose(
            "train",
            overrides=[
                *TINY,
                "progress=false",
                "checkpoint_every=1",  # stop_after_batches=1 leaves a checkpoint to resume from
                "task.goal=[40.0,0.0]",
                f"run_dir={root / 'run'}",
                f"mlflow.tracking_uri=sqlite:///{root}/mlflow.db",
                *overrides,
            ],
        )


def test_api_refuses_overwrite_replaces_resume_continues(first, tmp_path: Path) -> None:
    src, _ = first
    shutil.copytree(src / "run", tmp_path / "run")
    shutil.copy(src / "mlflow.db", tmp_path / "mlflow.db")
    ckpt = tmp_path / "run" / "checkpoint.pt"
    old = digest(ckpt)
    with pytest.raises(
        OutputExistsError, match=r"already holds another run \(.*seed: 0 -> 1.*\): .*overwrite=true"
    ):
        train(compose_train(tmp_path, "seed=1"))
    assert digest(ckpt) == old and n_runs(tmp_path / "mlflow.db") == 1

    (tmp_path / "run" / "eval" / "task1").mkdir(parents=True)  # an evaluation of the old run
    (tmp_path / "run" / "plots").mkdir(exist_ok=True)
    (tmp_path / "run" / "plots" / "old.png").write_bytes(b"old")
    old_decisions = (tmp_path / "run" / "decisions.jsonl").read_text().splitlines()
    (result,) = train(compose_train(tmp_path, "seed=1", "overwrite=true", "stop_after_batches=1"))
    assert result["status"] == "KILLED" and result["episodes"] < 8
    assert digest(ckpt) != old and n_runs(tmp_path / "mlflow.db") == 2
    assert not (tmp_path / "run" / "eval").exists()  # the old run's files went with it
    assert not (tmp_path / "run" / "plots" / "old.png").exists()
    decisions = (tmp_path / "run" / "decisions.jsonl").read_text().splitlines()
    assert max(json.loads(d)["episode"] for d in old_decisions) >= 7
    assert decisions and all(json.loads(d)["episode"] < result["episodes"] for d in decisions)

    (resumed,) = train(compose_train(tmp_path, f"resume={tmp_path / 'run'}"))
    assert resumed["status"] == "FINISHED" and resumed["episodes"] >= 8
    assert resumed["mlflow_run_id"] == result["mlflow_run_id"] and n_runs(tmp_path / "mlflow.db") == 2


@pytest.mark.parametrize("verbose", [False, True])
def test_training_logger_levels(tmp_path: Path, empty_db: Path, verbose: bool) -> None:
    shutil.copy(empty_db, tmp_path / "mlflow.db")
    cfg = compose_train(tmp_path, "episodes=4", f"verbose={str(verbose).lower()}")
    assert train(cfg)[0]["status"] == "FINISHED"
    level = logging.INFO if verbose else logging.WARNING
    for name in ("torchrl", "mlflow", "alembic"):
        assert logging.getLogger(name).level == level, name


@pytest.mark.parametrize(
    ("override", "line"),
    [
        ("algo.ppo.gamma=2", "algo.ppo.gamma must be in (0, 1], got 2.0"),
        ("algo.ppo.clip_epsilon=-1", "algo.ppo.clip_epsilon must be in (0, 1), got -1.0"),
    ],
)
def test_config_error_is_one_line_naming_the_field(tmp_path: Path, override: str, line: str) -> None:
    args = (override, f"run_dir={tmp_path / 'run'}", f"mlflow.tracking_uri=sqlite:///{tmp_path}/m.db")
    proc = cli("train", *args, cwd=tmp_path)
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [
        f"magaisil.train: error: {line}  (HYDRA_FULL_ERROR=1 for the full traceback)"
    ]
    assert not (tmp_path / "run" / "config.yaml").exists() and not (tmp_path / "m.db").exists()
    full = cli("train", *args, cwd=tmp_path, full_error=True)
    assert full.returncode == 1 and "Traceback (most recent call last)" in full.stderr
    assert f"ValueError: {line}" in full.stderr


def test_hydra_errors_are_one_line_too(tmp_path: Path) -> None:
    proc = cli("train", "algo=magail2", cwd=tmp_path)
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [  # the schemas registered in the group are no choices
        "magaisil.train: error: In 'train': Could not find 'algo/magail2' Available options in 'algo': bc "
        "filtered_bc gasil ippo magail magaisil  (HYDRA_FULL_ERROR=1 for the full traceback)"
    ]
    (tmp_path / "task").mkdir()
    for path in (tmp_path / "my_task.yaml", tmp_path / "task" / "my_task.yaml"):
        path.write_text(STRAIGHT)
    lines = {}
    for value in (tmp_path / "my_task.yaml", tmp_path / "task" / "my_task.yaml", tmp_path / "nosuch.yaml"):
        path = cli("evaluate", "checkpoint=x", f"task={value}", cwd=tmp_path)
        assert path.returncode == 1
        (lines[value.name if value.parent == tmp_path else "task/"],) = path.stderr.strip().splitlines()
    start = "magaisil.evaluate: error: task={}: a task file is given as --config-dir DIR task=NAME, for "
    start += "DIR/task/NAME.yaml ({})"
    assert lines == {
        "my_task.yaml": start.format(
            tmp_path / "my_task.yaml",
            f"here: put it in {tmp_path}/task/ and pass --config-dir {tmp_path} task=my_task",
        ),
        "task/": start.format(
            tmp_path / "task" / "my_task.yaml", f"here: --config-dir {tmp_path} task=my_task"
        ),  # already in a task/ folder: nothing to move
        "nosuch.yaml": start.format(tmp_path / "nosuch.yaml", f"there is no file {tmp_path / 'nosuch.yaml'}"),
    }


@pytest.mark.parametrize(
    ("app", "args", "line"),
    [
        ("train", ("algo.ppo.lrr=1",), "unknown key algo.ppo.lrr (close matches: lr)"),
        ("train", ("+algo.ppo.lrr=1",), "unknown key algo.ppo.lrr (close matches: lr)"),
        ("train", ("+episode=10",), "unknown key episode (close matches: episodes)"),
        ("evaluate", ("checkpoint=x", "+greedyy=false"), "unknown key greedyy (close matches: greedy)"),
        ("evaluate", ("checkpoint=x", "greedyy=false"), "unknown key greedyy (close matches: greedy)"),
        ("demos", ("+episode=3",), "unknown key episode (close matches: episodes)"),
        ("demos", ("episodes=0",), "episodes must be > 0, got 0"),
    ],
)
def test_an_unknown_key_fails_in_one_line_with_or_without_plus(
    tmp_path: Path, app: str, args: tuple[str, ...], line: str
) -> None:
    """Hydra's hint "To append to your config use +key=..." would let a typo in: the schemas are closed,
    so both forms fail naming the key and its close matches, before the heavy imports and with no run dir."""
    run = ("run_dir=run", "mlflow.tracking_uri=sqlite:///m.db") if app == "train" else ()
    imported, last = imports_and_error(app, *args, *run, cwd=tmp_path)
    assert last == f"magaisil.{app}: error: {line}  (HYDRA_FULL_ERROR=1 for the full traceback)"
    assert not imported & HEAVY
    assert not (tmp_path / "run").exists() and not (tmp_path / "m.db").exists()


@pytest.mark.skipif(torch.cuda.is_available(), reason="the CUDA device exists here")
@pytest.mark.parametrize("app", ["train", "evaluate", "demos"])
@pytest.mark.parametrize("device", ["cuda", "cuda:1"])
def test_cuda_that_is_not_there_fails_in_one_line_before_anything_is_created(
    tmp_path: Path, app: str, device: str
) -> None:
    args = ("checkpoint=x",) if app == "evaluate" else ()
    proc = cli(app, *args, f"device={device}", cwd=tmp_path)
    assert proc.returncode == 1
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith(f"magaisil.{app}: error: device={device}: ")
    if not torch.backends.cuda.is_built():
        assert f"this torch ({torch.__version__}) is built without CUDA" in line
        assert "make venv TORCH_INDEX=" in line
        imported, last = imports_and_error(app, *args, f"device={device}", cwd=tmp_path)
        assert last == line and not imported & HEAVY  # torch's build is read, torch is not imported
    else:
        assert "sees no GPU" in line
    assert list(tmp_path.iterdir()) == []  # no run dir, no Hydra output dir, no MLflow store


@pytest.mark.parametrize(
    ("app", "args"), [("demos", ("episodes=0",)), ("evaluate", ("checkpoint=x", "episodes=0"))]
)
def test_the_check_before_run_callback_fails_before_hydra_creates_anything(
    tmp_path: Path, app: str, args: tuple[str, ...]
) -> None:
    """magaisil.callbacks.CheckBeforeRun, in the app's hydra.callbacks (conf/demos_app.yaml,
    conf/evaluate.yaml): its config errors come before Hydra creates the run dir (.hydra/, the job's log),
    as training's do."""
    proc = cli(app, *args, cwd=tmp_path)
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [
        f"magaisil.{app}: error: episodes must be > 0, got 0  (HYDRA_FULL_ERROR=1 for the full traceback)"
    ]
    assert list(tmp_path.iterdir()) == []


def test_a_repeated_sweep_refuses_before_it_creates_anything(tmp_path: Path) -> None:
    """A sweep dir with a sweep, or jobs whose run dirs hold runs: one line fitting a sweep, nothing made."""
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    (sweep / "multirun.yaml").write_text("earlier: sweep\n")
    proc = cli("train", "--multirun", "seed=0,1", f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    assert proc.returncode == 1
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith(
        f"magaisil.train: error: hydra.sweep.dir={sweep} already holds a sweep (multirun.yaml)"
    )
    assert f"python -m magaisil.report {sweep}" in line and "resume=" not in line
    assert [p.name for p in sweep.iterdir()] == ["multirun.yaml"]
    assert (sweep / "multirun.yaml").read_text() == "earlier: sweep\n"

    taken = tmp_path / "outputs" / "runs" / "task1" / "magaisil-suboptimal" / "seed1"
    taken.mkdir(parents=True)
    (taken / "checkpoint.pt").write_bytes(b"an earlier run")
    fresh = tmp_path / "sweep2"
    proc = cli("train", "--multirun", "seed=0,1", f"hydra.sweep.dir={fresh}", cwd=tmp_path)
    assert proc.returncode == 1
    assert (
        proc.stderr.strip()
        .splitlines()[-1]
        .startswith(
            "magaisil.train: error: 1 of this sweep's 2 jobs would reuse run dirs that already hold runs "
            "(outputs/runs/task1/magaisil-suboptimal/seed1): run_dir='${hydra:runtime.output_dir}' gives"
        )
    )
    assert not fresh.exists() and sorted(p.name for p in taken.iterdir()) == ["checkpoint.pt"]
    assert not (taken.parent / "seed0").exists()


HEAVY = {"torch", "torchrl", "mlflow", "tensordict", "matplotlib"}


def imports_and_error(app: str, *args: str, cwd: Path) -> tuple[set[str], str]:
    """The top-level packages a failing command imported (``-X importtime``) and its last stderr line."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    env.pop("HYDRA_FULL_ERROR", None)
    proc = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", f"magaisil.{app}", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    imported = {
        line.split("|")[-1].strip().split(".")[0] for line in lines if line.startswith("import time:")
    }
    assert "hydra" in imported
    return imported, lines[-1]


def test_a_value_error_comes_first_and_before_the_heavy_imports(tmp_path: Path, first) -> None:
    """``episodes=-5`` into a run dir that holds a run: the value is named (not the run dir), and no torch,
    torchrl or MLflow module was imported to say so (the error takes ~1.5 s, not ~10)."""
    root, _ = first
    imported, line = imports_and_error("train", "episodes=-5", f"run_dir={root / 'run'}", cwd=tmp_path)
    assert (
        line
        == "magaisil.train: error: episodes must be > 0, got -5  (HYDRA_FULL_ERROR=1 for the full traceback)"
    )
    assert not imported & HEAVY


@pytest.mark.parametrize(
    ("app", "args", "start"),
    [
        ("evaluate", ("checkpoint=x", "nosuch=1"), "magaisil.evaluate: error: unknown key nosuch ("),
        ("demos", ("episodes=x",), "magaisil.demos: error: Error merging override episodes=x"),
    ],
)
def test_the_other_apps_config_errors_come_before_the_heavy_imports(
    tmp_path: Path, app: str, args: tuple[str, ...], start: str
) -> None:
    imported, line = imports_and_error(app, *args, cwd=tmp_path)
    assert line.startswith(start) and not imported & HEAVY


def test_a_users_task_file_through_demos_train_and_evaluate(tmp_path: Path, empty_db: Path) -> None:
    """``--config-dir DIR task=NAME`` in every app, on a task file this test writes."""
    (tmp_path / "mine" / "task").mkdir(parents=True)
    (tmp_path / "mine" / "task" / "straight.yaml").write_text(STRAIGHT)
    shutil.copy(empty_db, tmp_path / "mlflow.db")
    user = ("--config-dir", str(tmp_path / "mine"), "task=straight")
    store = tmp_path / "straight_demos.pt"
    demos = cli("demos", *user, "episodes=4", "num_envs=4", "plots=0", f"out={store}", cwd=tmp_path)
    assert demos.returncode == 0, demos.stderr[-3000:]
    assert "straight suboptimal: 4 completed episodes" in demos.stdout and store.is_file()
    train_ = cli(
        "train",
        *user,
        *TINY,
        f"demos.path={store}",
        "env.max_steps=32",  # episodes end within two batches whatever the untrained policy does
        f"run_dir={tmp_path / 'run'}",
        f"mlflow.tracking_uri=sqlite:///{tmp_path}/mlflow.db",
        cwd=tmp_path,
    )
    assert train_.returncode == 0, train_.stderr[-3000:]
    c = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    (run,) = c.search_runs([c.get_experiment_by_name("straight").experiment_id])
    assert run.data.params["task.goal"] == "[60.0, 0.0]" and run.info.status == "FINISHED"
    out = tmp_path / "eval"
    ev = cli(
        "evaluate", *user, f"checkpoint={tmp_path / 'run'}", f"out_dir={out}", "episodes=2", cwd=tmp_path
    )
    assert ev.returncode == 0, ev.stderr[-3000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert ev.stdout.startswith(
        f"straight: paper's test (1 start, greedy) success {metrics['success_rate']:.0%}"
    )
    assert metrics["mean_length"] <= 600


def test_a_resume_touches_only_its_run_and_a_finished_one_changes_nothing(first) -> None:
    """Last in this module: it extends ``first``'s run. Refused or finished resumes write nothing anywhere
    (no .hydra/ or log in the default run dir, no MLflow write); an extension writes only into its run."""
    root, _ = first
    run, default = root / "run", root / "outputs"
    before = {p: digest(p) for p in root.rglob("*") if p.is_file()}  # the run, .hydra/, mlflow.db
    done = load_checkpoint(run)["counters"]["episodes"]
    finished = cli("train", f"resume={run}", cwd=root)
    assert finished.returncode == 0, finished.stderr[-2000:]
    assert finished.stdout.strip().splitlines()[-1] == (
        f"run {run} is finished ({done} episodes, budget 8"
        + ("; its last batch's episodes complete" if done > 8 else "")
        + f"): nothing changed; resume={run} episodes=N with N > {done} extends it"
    )
    refusals = [
        (("resume=mine",), "resume=mine: no such run directory"),
        (
            (f"resume={run}", "algo.ppo.lr=0.1", "seed=0"),
            f"resume={run} runs the configuration it was started with: algo.ppo.lr=0.1 would change it; "
            "only episodes, device, progress, verbose may be given with resume=",
        ),
        ((f"resume={run}", "episodes=4"), f"episodes=4: run {run} has already trained {done} episodes"),
    ]
    for args, line in refusals:
        proc = cli("train", *args, cwd=root)
        assert proc.returncode == 1, args
        (only,) = proc.stderr.strip().splitlines()
        assert only.startswith(f"magaisil.train: error: {line}"), only
    assert {p: digest(p) for p in root.rglob("*") if p.is_file()} == before
    assert not (root / "mine").exists() and not default.exists()

    extended = cli("train", f"resume={run}", "episodes=12", "progress=false", cwd=root)
    assert extended.returncode == 0, extended.stderr[-2000:]
    state = load_checkpoint(run)
    assert state["counters"]["episodes"] >= 12 and state["closed"] is True
    assert OmegaConf.load(run / "config.yaml").episodes == 12
    (resumed,) = (run / ".hydra").glob("resume-*/overrides.yaml")
    assert f"resume={run}" in resumed.read_text()
    assert digest(run / ".hydra" / "overrides.yaml") == before[run / ".hydra" / "overrides.yaml"]
    assert not default.exists()  # nothing went to the default run dir
    assert n_runs(root / "mlflow.db") == 1
