"""The demos command: an existing store (a shipped dataset included) is only replaced with overwrite=true;
a user's task file is read through --config-dir and a bad one fails in one line naming the field."""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

from magaisil.data.demofile import read_demo_file, write_demo_file
from magaisil.data.demos import DATASET_DIR, DemoStore, DemoStoreError, demo_paths
from magaisil.demos import locate_store
from magaisil.train import CONF_DIR

REPO = Path(CONF_DIR).parent
SMALL = ("episodes=2", "num_envs=2", "plots=0")
TASK = """\
name: straight
width: {width}
centerline: [[-60.0, 0.0], [120.0, 0.0]]
goal: [60.0, 0.0]
leader_start: {{position: [18.0, 0.0], heading_deg: 0.0}}
follower_start: {{position: [1.0, 0.0], heading_deg: 0.0}}
obstacles: []
"""


def demos(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    env.pop("HYDRA_FULL_ERROR", None)
    return subprocess.run(
        [sys.executable, "-m", "magaisil.demos", *args, f"hydra.run.dir={cwd / 'plots'}"],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def user_task(tmp_path: Path, width: float) -> tuple[str, str, str]:
    (tmp_path / "mine" / "task").mkdir(parents=True, exist_ok=True)
    (tmp_path / "mine" / "task" / "straight.yaml").write_text(TASK.format(width=width))
    return "--config-dir", str(tmp_path / "mine"), "task=straight"


def test_a_shipped_dataset_is_not_replaced_without_overwrite(tmp_path: Path) -> None:
    shipped = demo_paths("task1", "suboptimal")[0]
    before = hashlib.sha256(shipped.read_bytes()).hexdigest()
    proc = demos("task=task1", "expert=suboptimal", *SMALL, f"out={shipped}", cwd=tmp_path)  # make demos
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [
        f"magaisil.demos: error: {shipped} already exists: overwrite=true replaces it, or another out=... "
        "keeps it  (HYDRA_FULL_ERROR=1 for the full traceback)"
    ]
    assert hashlib.sha256(shipped.read_bytes()).hexdigest() == before
    mine = demos("task=task1", "expert=suboptimal", *SMALL, cwd=tmp_path)  # a user's: under outputs/
    assert mine.returncode == 0, mine.stderr[-2000:]
    assert mine.stdout.splitlines()[1:3] == [  # training takes it from now on, and says so here too
        "  store: outputs/datasets/task1_suboptimal.pt",
        f"  training uses it, not the shipped {shipped} (demos.path=... for that)",
    ]
    assert (
        DemoStore.load(tmp_path / "outputs" / "datasets" / "task1_suboptimal.pt").metadata["task"] == "task1"
    )
    assert hashlib.sha256(shipped.read_bytes()).hexdigest() == before


def train_cfg(*overrides: str) -> DictConfig:
    """The training app's config (what ``locate_store`` reads: task, demos, the world)."""
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        return compose("train", overrides=list(overrides))


def test_a_missing_dataset_names_the_command_and_those_there(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FileNotFoundError) as err:
        locate_store(train_cfg("task=task2", "demos=suboptimal", "demos.name=noisy"))
    text = str(err.value)
    assert "`python -m magaisil.demos task=task2 expert=noisy` records them (into outputs/datasets/" in text
    assert str(demo_paths("task1", "optimal")[0]) in text  # the shipped ones are listed
    assert locate_store(train_cfg("demos=optimal")) is None  # shipped: the default path
    (tmp_path / "outputs" / "datasets").mkdir(parents=True)
    shutil.copy(demo_paths("task2", "suboptimal")[0], tmp_path / "outputs" / "datasets" / "task2_noisy.pt")
    noisy = train_cfg("task=task2", "demos=suboptimal", "demos.name=noisy")
    assert locate_store(noisy) == Path("outputs/datasets/task2_noisy.pt")


def test_a_users_recording_under_a_shipped_name_is_used_and_says_so(
    tmp_path: Path, monkeypatch, caplog
) -> None:
    """outputs/datasets/task1_suboptimal.pt (a user's re-recording) before datasets/task1_suboptimal.pt,
    with a log line naming the shipped file and the way back to it; demos.path=<shipped> takes that."""
    monkeypatch.chdir(tmp_path)
    mine = tmp_path / "outputs" / "datasets" / "task1_suboptimal.pt"
    mine.parent.mkdir(parents=True)
    shipped = demo_paths("task1", "suboptimal")[0]
    shutil.copy(demo_paths("task1", "optimal")[0], mine)  # any Task I store: its bytes say whose it is
    with caplog.at_level(logging.INFO, logger="magaisil.demos"):
        assert locate_store(train_cfg()) == Path("outputs/datasets/task1_suboptimal.pt")
    assert caplog.messages == [
        f"demos: your recording outputs/datasets/task1_suboptimal.pt, not the shipped {shipped} "
        f"(demos.path={shipped} for that)"
    ]
    caplog.clear()
    assert locate_store(train_cfg(f"demos.path={shipped}")) is None and caplog.messages == []
    assert locate_store(train_cfg("demos=optimal")) is None  # no recording of its own: the shipped one
    assert locate_store(train_cfg("task=task2")) is None


def test_a_formation_finds_its_own_recording_and_refuses_anothers(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    pair = train_cfg("env.num_followers=2")
    with pytest.raises(FileNotFoundError) as err:  # the shipped pair's demonstrations are not theirs
        locate_store(pair)
    assert (
        "demos: no suboptimal demonstrations for task1 at outputs/datasets/task1_suboptimal-2followers.pt or "
        f"{DATASET_DIR / 'task1_suboptimal-2followers.pt'}: `python -m magaisil.demos task=task1 "
        "expert=suboptimal env.num_followers=2` records them"
    ) in str(err.value)
    shipped = demo_paths("task1", "suboptimal")[0]
    with pytest.raises(DemoStoreError) as err:  # named on purpose: refused all the same, in one line
        locate_store(train_cfg("env.num_followers=2", f"demos.path={shipped}"))
    assert str(err.value) == (
        f"demonstration file {shipped} holds a formation of 1 follower(s), this run has 2: "
        "`python -m magaisil.demos task=task1 expert=suboptimal env.num_followers=2` records theirs"
    )
    with pytest.raises(DemoStoreError, match="made with nomoto dynamics, this run uses manoeuvring"):
        locate_store(train_cfg("env=manoeuvring", f"demos.path={shipped}"))
    assert locate_store(train_cfg("env=manoeuvring")) is None  # its own shipped datasets
    # the 2-follower store the recorder writes by default is the one a 2-follower run finds
    state = read_demo_file(shipped)
    state["metadata"]["num_followers"] = 2
    mine = write_demo_file(tmp_path / "outputs" / "datasets" / "task1_suboptimal-2followers.pt", state)
    assert locate_store(pair) == Path("outputs/datasets/task1_suboptimal-2followers.pt")
    assert mine.is_file()
    with pytest.raises(DemoStoreError, match=r"holds a formation of 2 follower\(s\), this run has 1"):
        locate_store(train_cfg(f"demos.path={mine}"))


def test_a_pairs_recording_is_named_for_its_formation(tmp_path: Path) -> None:
    """The issue's recording: env.num_followers=2 writes task1_suboptimal-2followers.pt (the pair's name
    stays the pair's) and records its formation."""
    proc = demos("task=task1", "expert=suboptimal", "env.num_followers=2", *SMALL, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = tmp_path / "outputs" / "datasets"
    assert sorted(p.name for p in out.iterdir()) == [
        "task1_suboptimal-2followers.pt",
        "task1_suboptimal-2followers_episodes.npz",
    ]
    state = read_demo_file(out / "task1_suboptimal-2followers.pt", expect={"num_followers": 2})
    assert state["metadata"]["num_followers"] == 2 and state["metadata"]["dynamics"] == "nomoto"
    ids = {g: set(state["groups"][g]["episode"].tolist()) for g in ("leader", "follower")}
    assert len(ids["follower"]) == 2 * len(ids["leader"]) == 4  # two episodes, two followers each
    assert "training uses it" not in proc.stdout  # nothing shipped of that name to stand in for


def test_overwrite_replaces_a_store_recorded_on_a_users_task(tmp_path: Path) -> None:
    out = tmp_path / "straight.pt"
    out.write_bytes(b"an earlier store")
    refused = demos(*user_task(tmp_path, 30.0), *SMALL, f"out={out}", cwd=tmp_path)
    assert refused.returncode == 1 and f"{out} already exists" in refused.stderr
    assert out.read_bytes() == b"an earlier store"
    proc = demos(*user_task(tmp_path, 30.0), *SMALL, f"out={out}", "overwrite=true", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    store = DemoStore.load(out)
    assert store.metadata["task"] == "straight" and store.metadata["expert_success_rate"] > 0
    assert proc.stdout.startswith("straight suboptimal: 2 completed episodes")


def test_a_bad_task_file_fails_in_one_line_naming_the_field(tmp_path: Path) -> None:
    proc = demos(*user_task(tmp_path, -1.0), *SMALL, f"out={tmp_path / 'x.pt'}", cwd=tmp_path)
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == [
        "magaisil.demos: error: task straight: width must be > 0 m, got -1.0"
        "  (HYDRA_FULL_ERROR=1 for the full traceback)"
    ]
    assert not (tmp_path / "x.pt").exists()


def test_each_recording_keeps_its_plots_beside_its_store(tmp_path: Path) -> None:
    """Plots go beside the store (``<store>_plots/``), not into a folder the next recording of the same
    task and expert reuses; like the store, they are replaced only with overwrite=true."""
    args = ("task=task1", "expert=suboptimal", "episodes=2", "num_envs=2", "plots=1")
    first = demos(*args, f"out={tmp_path / 'a.pt'}", cwd=tmp_path)
    assert first.returncode == 0, first.stderr[-2000:]
    plots = tmp_path / "a_plots"
    assert sorted(p.name for p in plots.iterdir()) == ["episode_000.png", "trajectories.png"]
    assert first.stdout.strip().splitlines()[-1] == f"  plots: {plots}"
    before = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in plots.iterdir()}
    second = demos(*args, "seed=1", f"out={tmp_path / 'b.pt'}", cwd=tmp_path)
    assert second.returncode == 0, second.stderr[-2000:]
    assert sorted(p.name for p in (tmp_path / "b_plots").iterdir()) == ["episode_000.png", "trajectories.png"]
    assert {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in plots.iterdir()} == before
    (tmp_path / "a.pt").unlink()  # plots left without their store are not replaced silently either
    (tmp_path / "a_episodes.npz").unlink()
    refused = demos(*args, f"out={tmp_path / 'a.pt'}", cwd=tmp_path)
    assert refused.returncode == 1
    assert refused.stderr.strip().splitlines() == [
        f"magaisil.demos: error: {plots} already exists: overwrite=true replaces it, or another out=... "
        "keeps it  (HYDRA_FULL_ERROR=1 for the full traceback)"
    ]
    assert {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in plots.iterdir()} == before
