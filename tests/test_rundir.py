"""Run directories are never reused by accident: a run claims a fresh directory by writing its config.yaml
exclusively, refuses an occupied one in one line naming the way on, replaces only a run's own files
on overwrite, and gives an unstarted directory back when it fails before its first checkpoint."""

from __future__ import annotations

from pathlib import Path

import pytest
from omegaconf import OmegaConf

from magaisil import rundir
from magaisil.rundir import (
    CLAIM,
    OutputExistsError,
    claim_run_dir,
    drop_aside,
    refuse_existing_output,
    release_claim,
    seed_configs,
)
from magaisil.training.checkpoint import CHECKPOINT_NAME, RUN_ID

CONFIG = "seed: 0\nepisodes: 10\n"


def one_line(err: pytest.ExceptionInfo) -> str:
    text = str(err.value)
    assert "\n" not in text
    return text


def test_claims_a_fresh_directory_by_writing_its_config(tmp_path: Path) -> None:
    run = tmp_path / "runs" / "a"
    claim = claim_run_dir(run, CONFIG, overwrite=False)
    assert claim == run / CLAIM == run / "config.yaml"
    assert claim.read_text() == CONFIG
    assert sorted(p.name for p in run.iterdir()) == ["config.yaml", RUN_ID]
    assert len((run / RUN_ID).read_text().strip()) == 32  # the directory's identity, a fresh uuid


def test_a_job_that_claims_between_the_check_and_the_create_wins(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The race of two parallel jobs: the other job's claim lands after this job's existence check passed;
    the exclusive create makes this job refuse, and the other job's config.yaml stays as it wrote it."""
    run = tmp_path / "a"
    check = rundir.refuse_existing_run

    def check_then_the_other_job_claims(run_dir, overwrite, config=None):
        check(run_dir, overwrite, config)
        Path(run_dir).mkdir(parents=True, exist_ok=True)
        (Path(run_dir) / CLAIM).write_text("the other job\n")

    monkeypatch.setattr(rundir, "refuse_existing_run", check_then_the_other_job_claims)
    with pytest.raises(FileExistsError):
        claim_run_dir(run, CONFIG, overwrite=False)
    assert (run / CLAIM).read_text() == "the other job\n" and not (run / RUN_ID).exists()


def test_refuses_an_occupied_directory_in_one_line(tmp_path: Path) -> None:
    run = tmp_path / "a"
    claim_run_dir(run, CONFIG, overwrite=False)
    with pytest.raises(OutputExistsError) as err:  # claimed, never checkpointed
        claim_run_dir(run, CONFIG, overwrite=False)
    assert one_line(err) == (
        f"run_dir={run} holds a run that stopped before its first checkpoint (config.yaml only, nothing "
        f"to resume): overwrite=true starts it again; another run_dir=... keeps it"
    )
    (run / CHECKPOINT_NAME).write_bytes(b"a checkpoint")
    with pytest.raises(OutputExistsError) as err:  # the same run: resume it
        claim_run_dir(run, CONFIG, overwrite=False)
    assert one_line(err) == (
        f"run_dir={run} already holds a run (checkpoint.pt, config.yaml): resume={run} continues it; "
        f"another run_dir=... or overwrite=true replaces it"
    )
    with pytest.raises(OutputExistsError) as err:  # a larger budget: the resume that extends it
        claim_run_dir(run, "seed: 0\nepisodes: 25\n", overwrite=False)
    assert f"resume={run} episodes=25 continues it" in one_line(err)
    with pytest.raises(OutputExistsError) as err:  # another configuration: not offered for resuming
        claim_run_dir(run, "seed: 1\nepisodes: 10\n", overwrite=False)
    assert one_line(err) == (
        f"run_dir={run} already holds another run (seed: 0 -> 1): another run_dir=... (or label=..., "
        f"for the default run dir) keeps both; overwrite=true replaces it"
    )
    assert (run / CLAIM).read_text() == CONFIG  # nothing was touched


def test_overwrite_replaces_the_run_files_only_and_claims_again(tmp_path: Path) -> None:
    run = tmp_path / "a"
    claim_run_dir(run, CONFIG, overwrite=False)
    for name in (CHECKPOINT_NAME, CHECKPOINT_NAME + ".tmp", "decisions.jsonl", "notes.txt"):
        (run / name).write_text("earlier")
    (run / "plots").mkdir()
    (run / "plots" / "curve.png").write_bytes(b"png")
    claim = claim_run_dir(run, "seed: 1\nepisodes: 10\n", overwrite=True)
    assert claim.read_text() == "seed: 1\nepisodes: 10\n"
    assert sorted(p.name for p in run.iterdir()) == ["config.yaml", RUN_ID]  # the old run is aside
    (run / CHECKPOINT_NAME).write_text("the new run's first")
    drop_aside(run)  # the new run has its first checkpoint
    assert sorted(p.name for p in run.iterdir()) == [CHECKPOINT_NAME, "config.yaml", "notes.txt", RUN_ID]
    assert (run / CHECKPOINT_NAME).read_text() == "the new run's first"  # a user's file stays


def test_release_frees_a_directory_without_checkpoint_only(tmp_path: Path) -> None:
    claim = claim_run_dir(tmp_path / "a", CONFIG, overwrite=False)
    release_claim(claim)
    assert not claim.exists()
    assert claim_run_dir(tmp_path / "a", CONFIG, overwrite=False) == claim  # free again
    (claim.parent / CHECKPOINT_NAME).write_bytes(b"a checkpoint")
    release_claim(claim)  # a run with a checkpoint keeps its claim
    assert claim.read_text() == CONFIG


def test_refuse_existing_output_names_the_field(tmp_path: Path) -> None:
    out = tmp_path / "metrics.json"
    refuse_existing_output(out, "out_dir", overwrite=False)  # nothing there: fine
    out.write_text("{}")
    refuse_existing_output(out, "out_dir", overwrite=True)
    with pytest.raises(OutputExistsError) as err:
        refuse_existing_output(out, "out_dir", overwrite=False)
    advice = "overwrite=true replaces it, or another out_dir=... keeps it"
    assert one_line(err) == f"{out} already exists: {advice}"


def test_seed_configs_give_each_seed_of_a_batch_its_own_run_dir(tmp_path: Path) -> None:
    shared = OmegaConf.create({"seed": 0, "seeds": [3, 5], "run_dir": str(tmp_path / "b")})
    assert [(c.seed, c.seeds, c.run_dir) for c in seed_configs(shared)] == [
        (3, None, str(tmp_path / "b" / "seed3")),
        (5, None, str(tmp_path / "b" / "seed5")),
    ]
    own = OmegaConf.create({"seed": 0, "seeds": [3, 5], "run_dir": str(tmp_path) + "/s${seed}"})
    assert [c.run_dir for c in seed_configs(own)] == [str(tmp_path / "s3"), str(tmp_path / "s5")]
    solo = OmegaConf.create({"seed": 7, "seeds": None, "run_dir": str(tmp_path / "c")})
    assert [(c.seed, c.run_dir) for c in seed_configs(solo)] == [(7, str(tmp_path / "c"))]


def test_a_seed_batch_has_its_own_default_run_dir_apart_from_its_first_seeds_solo_run() -> None:
    """The README's one-job line (``seed=0``) and then its batch line (``seeds=[0,...,9]``) do not collide:
    the batch's runs are ``.../seeds0-9/seed<k>``, the directory ``resume=`` takes for the batch."""
    from hydra import compose, initialize_config_dir

    from magaisil.train import CONF_DIR, batch_dir

    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        solo = seed_configs(compose("train", overrides=["seed=0"]))
        batch = seed_configs(compose("train", overrides=["seeds=[0,1,2,3,4,5,6,7,8,9]"]))
        odd = seed_configs(compose("train", overrides=["seeds=[0,5]"]))
    label = "outputs/runs/task1/magaisil-suboptimal"
    assert [c.run_dir for c in solo] == [f"{label}/seed0"]
    assert [c.run_dir for c in batch] == [f"{label}/seeds0-9/seed{k}" for k in range(10)]
    assert [(c.seed, c.seeds) for c in batch[:2]] == [(0, None), (1, None)]
    assert batch_dir([c.run_dir for c in batch]) == f"{label}/seeds0-9"
    assert [c.run_dir for c in odd] == [f"{label}/seeds0_5/seed0", f"{label}/seeds0_5/seed5"]
