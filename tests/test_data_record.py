"""The shipped demonstration datasets against the recorder and against what the expert configs say.

Re-recording a dataset with the recorder's settings (``conf/demos_app.yaml``) must reproduce it: the
demonstrations are the learner's only supervision, so a change of the world or the experts that alters
them must re-record them in the same commit. The expert configs' comments state each expert's measured
success rate and distance swing per task; they are checked against the shipped data.

A re-recording reproduces the expert's actions exactly (they are discrete) and the observations within
``OBS_ATOL``: the world runs in float32 and a CPU's kernels round differently (``ATEN_CPU_CAPABILITY``), and
over a ~220-step episode the difference grows. Measured on an AMD EPYC (native AVX2 and
``ATEN_CPU_CAPABILITY=avx2`` identical, and ``default``), each in a fresh process, against the shipped
datasets (recorded on another CPU), the first two episodes of Task I with the sub-optimal expert differ by
at most 1.9e-6 m (AVX2) and 1.2e-4 m (default) with the Nomoto model, 2.5e-4 m and 7.5e-4 m with the
manoeuvring one; headings (the follower's second entry, in rad) by at most 6.7e-6. ``OBS_ATOL = 5e-3`` (5 mm
on sonar ranges up to 33 m) is 6.7x the widest of these, and over 3x the widest two CPUs other than the
recording one can be apart (twice it). A changed world or expert changes the actions, which must be equal.
"""

from __future__ import annotations

import os
import re

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from magaisil.data.demos import DemoStore, demo_paths
from magaisil.data.record import record_episodes
from magaisil.envs.core import FOLLOWER_OBS, LEADER_OBS
from magaisil.envs.experts import load_expert_config
from magaisil.envs.geometry import BUILTIN_TASKS, CONF_DIR, load_task

EXPERTS = ("optimal", "suboptimal", "suboptimal_safe")
MANOEUVRING_EXPERTS = ("optimal", "suboptimal")  # the safe expert has no manoeuvring datasets
DATASETS = [(task, expert) for task in BUILTIN_TASKS for expert in EXPERTS]
TASK_NUMERAL = {"task1": "I", "task2": "II", "task3": "III"}
RECORDER = OmegaConf.load(CONF_DIR / "demos_app.yaml")  # the settings the shipped datasets were made with
OBS_ATOL = 5e-3  # metres (radians for the heading entry); measured spread in the module docstring
SLOW = pytest.mark.skipif(
    os.environ.get("MAGAISIL_SLOW_TESTS") != "1",
    reason="slow (~2-3 min on 2 cores): set MAGAISIL_SLOW_TESTS=1 to run it",
)


def rerecord(task: str, expert: str, episodes: int, dynamics: str = "nomoto") -> tuple[DemoStore, float]:
    """The first ``episodes`` completed episodes the recorder makes (the manoeuvring model's expert is
    ``conf/expert/<expert>_manoeuvring.yaml``)."""
    manoeuvring = dynamics == "manoeuvring"
    recorded, success_rate = record_episodes(
        load_task(task),
        load_expert_config(f"{expert}_manoeuvring" if manoeuvring else expert),
        episodes,
        num_envs=RECORDER.num_envs,
        seed=RECORDER.seed,
        successful_only=True,
        **({"dynamics": {"model": "manoeuvring"}} if manoeuvring else {}),
    )
    obs_dims = {"leader": LEADER_OBS, "follower": FOLLOWER_OBS}
    return DemoStore.from_episodes(recorded, task=task, expert=expert, obs_dims=obs_dims), success_rate


def assert_reproduces(
    task: str, expert: str, episodes: int, dynamics: str = "nomoto"
) -> tuple[DemoStore, float]:
    """Re-record the first ``episodes`` episodes: actions identical, observations within ``OBS_ATOL``."""
    fresh, success_rate = rerecord(task, expert, episodes, dynamics)
    shipped = DemoStore.load(demo_paths(task, expert, dynamics=dynamics)[0])
    where = (task, expert, dynamics)
    for group in shipped.groups:
        new, old = fresh.data(group), shipped.data(group)
        old = old[torch.isin(old["episode"], new["episode"].unique())]  # the same trajectory ids
        assert new.shape == old.shape, (*where, group)
        assert torch.equal(new["episode"], old["episode"]) and torch.equal(new["step"], old["step"])
        assert torch.equal(new["action"], old["action"]), (*where, group)
        gap = (new["observation"] - old["observation"]).abs().max().item()
        assert gap <= OBS_ATOL, (*where, group, gap)
    return shipped, success_rate


@pytest.mark.numerics
def test_rerecording_the_training_default_reproduces_its_first_two_episodes() -> None:
    # Task I with the sub-optimal expert: the demonstrations of every default training run.
    assert_reproduces("task1", "suboptimal", episodes=2)


@pytest.mark.slow
@pytest.mark.numerics
@SLOW
@pytest.mark.parametrize(("task", "expert"), DATASETS)
def test_rerecording_reproduces_every_shipped_dataset(task: str, expert: str) -> None:
    shipped, success_rate = assert_reproduces(task, expert, episodes=RECORDER.episodes)
    assert shipped.metadata["num_episodes"] == RECORDER.episodes
    assert success_rate == shipped.metadata["expert_success_rate"]


def documented(expert: str) -> tuple[dict[str, float], dict[str, tuple[float, float]]]:
    """The success rates and distance swings per task that ``conf/expert/<expert>.yaml`` states."""
    text = (CONF_DIR / "expert" / f"{expert}.yaml").read_text()
    success_line = re.search(r"^#\s+success: (.*)$", text, re.M)
    swing_line = re.search(r"^#\s+distance swing \(g_F, 5th-95th percentile\): (.*)$", text, re.M)
    assert success_line and swing_line, f"conf/expert/{expert}.yaml states no measured success or swing"
    by_numeral = {v: k for k, v in TASK_NUMERAL.items()}
    success = {by_numeral[n]: int(p) / 100 for n, p in re.findall(r"Task (I+) (\d+) %", success_line[1])}
    swing = {
        by_numeral[n]: (float(lo), float(hi))
        for n, lo, hi in re.findall(r"Task (I+) (\d+)-(\d+) m", swing_line[1])
    }
    assert set(success) == set(swing) == set(BUILTIN_TASKS), (expert, success, swing)
    return success, swing


@pytest.mark.parametrize("expert", EXPERTS)
def test_the_expert_configs_state_the_measured_success_and_swing(expert: str) -> None:
    success, swing = documented(expert)
    for task in BUILTIN_TASKS:
        store = DemoStore.load(demo_paths(task, expert)[0])
        measured = store.metadata["expert_success_rate"]  # the recorder's, over every episode it ran
        assert measured == pytest.approx(success[task], abs=0.01), (task, expert, measured)
        g = store.data("follower")["observation"][:, 0].numpy()  # g_F, the follower's distance to the leader
        lo, hi = np.percentile(g, [5, 95])
        assert (lo, hi) == pytest.approx(swing[task], abs=0.5), (task, expert, lo, hi)
        lengths = np.unique(store.data("leader")["episode"].numpy(), return_counts=True)[1]
        assert 214 <= lengths.min() and lengths.max() <= 224  # conf/env/default.yaml: ~217-221 steps


def measured(task: str, expert: str) -> tuple[float, float]:
    """The recorder's success rate and the width of the 5th-95th percentile band of g_F."""
    store = DemoStore.load(demo_paths(task, expert)[0])
    lo, hi = np.percentile(store.data("follower")["observation"][:, 0].numpy(), [5, 95])
    return store.metadata["expert_success_rate"], hi - lo


def test_the_sub_optimal_expert_is_worse_where_the_paper_says() -> None:
    # Fewer completed runs on Task I, and on Task III, whose bends the optimal follower takes at 16-18 m,
    # a distance swing more than twice as wide.
    assert measured("task1", "suboptimal")[0] < measured("task1", "optimal")[0] - 0.2
    assert measured("task3", "suboptimal")[1] > 2 * measured("task3", "optimal")[1]


@pytest.mark.parametrize("expert", MANOEUVRING_EXPERTS)
def test_the_manoeuvring_experts_state_their_measured_success_and_swing(expert: str) -> None:
    # conf/expert/<expert>_manoeuvring.yaml against datasets/<task>_<expert>_manoeuvring.pt.
    success, swing = documented(f"{expert}_manoeuvring")
    for task in BUILTIN_TASKS:
        store = DemoStore.load(demo_paths(task, expert, dynamics="manoeuvring")[0])
        assert store.metadata["dynamics"] == "manoeuvring"
        assert store.metadata["expert_success_rate"] == pytest.approx(success[task], abs=0.01), task
        g = store.data("follower")["observation"][:, 0].numpy()
        assert tuple(np.percentile(g, [5, 95])) == pytest.approx(swing[task], abs=0.5), (task, expert)


@pytest.mark.numerics
def test_rerecording_a_manoeuvring_dataset_reproduces_it() -> None:
    shipped, success_rate = assert_reproduces("task1", "suboptimal", episodes=2, dynamics="manoeuvring")
    assert success_rate > 0 and shipped.metadata["dynamics"] == "manoeuvring"
