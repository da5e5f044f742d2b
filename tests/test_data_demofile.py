"""The demonstration file format: atomic checksummed writes, and reads that refuse a damaged file, another
format version or metadata other than the caller relies on, each in one line naming the file."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from magaisil.data.demofile import (
    FORMAT_VERSION,
    MAGIC,
    DemoStoreError,
    formation,
    read_demo_file,
    write_demo_file,
)

METADATA = {
    "task": "task1",
    "expert": "suboptimal",
    "obs_dims": {"leader": 6, "follower": 8},
    "n_actions": 5,
    "format_version": FORMAT_VERSION,
    "num_episodes": 2,
    "created": "2026-01-01T00:00:00+00:00",
}


def payload(**metadata: object) -> dict:
    return {
        "metadata": {**METADATA, **metadata},
        "groups": {"leader": {"action": torch.tensor([0, 4, 2])}},
        "episode_returns": {"leader": {0: 6.0}},
    }


@pytest.fixture
def path(tmp_path: Path) -> Path:
    return write_demo_file(tmp_path / "demos" / "d.pt", payload())


def test_write_then_read_gives_the_payload_back_and_leaves_no_temp_file(path: Path) -> None:
    assert [p.name for p in path.parent.iterdir()] == ["d.pt"]
    raw = path.read_bytes()
    assert raw.startswith(MAGIC) and raw[len(MAGIC) + 64 : len(MAGIC) + 65] == b"\n"  # magic, sha256, \n
    state = read_demo_file(path, expect={"task": "task1", "obs_dims": {"leader": 6, "follower": 8}})
    assert state["metadata"] == METADATA
    assert state["groups"]["leader"]["action"].tolist() == [0, 4, 2]
    assert state["episode_returns"] == {"leader": {0: 6.0}}


def test_read_rejects_mismatched_expectations(path: Path) -> None:
    with pytest.raises(DemoStoreError, match=r"d\.pt: task mismatch, expected 'task2', found 'task1'"):
        read_demo_file(path, expect={"task": "task2"})
    with pytest.raises(DemoStoreError, match=r"obs_dims mismatch, expected \{'leader': 7, 'follower': 8\}"):
        read_demo_file(path, expect={"obs_dims": {"leader": 7, "follower": 8}})
    with pytest.raises(DemoStoreError, match="unknown field 'colour'"):
        read_demo_file(path, expect={"colour": "red"})
    # "dynamics" is optional: a file without it counts as Nomoto's, and another model is refused
    assert read_demo_file(path, expect={"dynamics": "nomoto"})["metadata"].get("dynamics") is None
    with pytest.raises(DemoStoreError, match="made with nomoto dynamics, this run uses manoeuvring"):
        read_demo_file(path, expect={"dynamics": "manoeuvring"})


def test_read_rejects_damaged_files(path: Path, tmp_path: Path) -> None:
    raw = path.read_bytes()
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(DemoStoreError, match=r"truncated\.pt: checksum mismatch"):
        read_demo_file(truncated)
    flipped = bytearray(raw)
    middle = len(raw) // 2
    flipped[middle : middle + 4] = bytes(b ^ 0xFF for b in flipped[middle : middle + 4])
    damaged = tmp_path / "flipped.pt"
    damaged.write_bytes(bytes(flipped))
    with pytest.raises(DemoStoreError, match=r"flipped\.pt: checksum mismatch"):
        read_demo_file(damaged)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"hello")
    with pytest.raises(DemoStoreError, match="bad header"):
        read_demo_file(garbage)
    with pytest.raises(DemoStoreError, match=r"missing\.pt: not found"):
        read_demo_file(tmp_path / "missing.pt")


def test_read_rejects_other_format_version(tmp_path: Path) -> None:
    path = write_demo_file(tmp_path / "future.pt", payload(format_version=99))
    with pytest.raises(DemoStoreError, match="format_version is 99, this code reads 1"):
        read_demo_file(path)


def formation_payload(followers: int, **metadata: object) -> dict:
    """Two episodes (0 and 1) of a leader and ``followers`` followers, trajectory ids ``episode * 100 +
    agent index`` as the store numbers them; each trajectory two steps long."""
    ids = {
        "leader": [e * 100 for e in (0, 1) for _ in range(2)],
        "follower": [e * 100 + i for e in (0, 1) for i in range(1, followers + 1) for _ in range(2)],
    }
    return {
        "metadata": {**METADATA, **metadata},
        "groups": {g: {"episode": torch.tensor(v)} for g, v in ids.items()},
        "episode_returns": {g: {i: 1.0 for i in set(v)} for g, v in ids.items()},
    }


def test_a_file_of_another_formation_is_refused_naming_both(tmp_path: Path) -> None:
    path = write_demo_file(tmp_path / "pair.pt", formation_payload(1, num_followers=1))
    assert formation(read_demo_file(path, expect={"num_followers": 1})) == 1
    with pytest.raises(DemoStoreError) as err:
        read_demo_file(path, expect={"num_followers": 2})
    assert str(err.value) == (
        f"demonstration file {path} holds a formation of 1 follower(s), this run has 2: "
        "`python -m magaisil.demos task=task1 expert=suboptimal env.num_followers=2` records theirs"
    )
    manoeuvring = write_demo_file(
        tmp_path / "m.pt", formation_payload(2, num_followers=2, dynamics="manoeuvring")
    )
    with pytest.raises(
        DemoStoreError,
        match=r"formation of 2 follower\(s\), this run has 1: `python -m "
        r"magaisil\.demos task=task1 env=manoeuvring expert=suboptimal_manoeuvring` records",
    ):
        read_demo_file(manoeuvring, expect={"num_followers": 1})


@pytest.mark.parametrize("followers", [1, 2, 3])
def test_a_file_from_before_the_field_is_counted_by_its_trajectories(tmp_path: Path, followers: int) -> None:
    # A recording made before "num_followers" was written (the shipped six; a user's 2-follower one)
    path = write_demo_file(tmp_path / "old.pt", formation_payload(followers))
    state = read_demo_file(path, expect={"num_followers": followers})
    assert "num_followers" not in state["metadata"] and formation(state) == followers
    other = 1 if followers > 1 else 2
    with pytest.raises(
        DemoStoreError, match=rf"formation of {followers} follower\(s\), this run has {other}"
    ):
        read_demo_file(path, expect={"num_followers": other})
