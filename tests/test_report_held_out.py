"""The held-out seeds are named before anything runs: conf/report/replication.yaml names
them, the paper-claims preset trains them beside its 30 main seeds, and neither holds out the tuning seed.
The judgement on them: tests/test_report_replication.py."""

from __future__ import annotations

from pathlib import Path

import yaml

from magaisil.report.replication import load_split, main_and_held, split_seeds

CONF = Path(__file__).resolve().parents[1] / "conf"


def preset_batches(name: str) -> list[list[int]]:
    """The seed batches a preset sweeps (its own or its parent's ``hydra.sweeper.params.seeds``)."""
    cfg = yaml.safe_load((CONF / "experiment" / f"{name}.yaml").read_text())
    seeds = (cfg.get("hydra", {}).get("sweeper") or {}).get("params", {}).get("seeds")
    if seeds is None:
        parent = next(d for d in cfg["defaults"] if d != "_self_")
        return preset_batches(parent)
    return [yaml.safe_load(f"[{b}]") for b in seeds.strip("[]").split("],[")]


def test_the_preset_trains_the_held_out_seeds_named_before_it_runs() -> None:
    split = load_split()
    assert split.held_out == tuple(range(30, 40)) and 0 in split.tuning and 0 not in split.held_out
    for preset in ("paper_claims", "paper_claims_full"):
        batches = preset_batches(preset)
        seeds = sorted(s for b in batches for s in b)
        assert seeds == list(range(40)), preset  # 30 main seeds and the ten held out, each once
        assert [30 + k for k in range(10)] in batches  # the held-out ten are one job of their own
        main, held = main_and_held(seeds, split)
        assert main == tuple(range(30)) and held == tuple(range(30, 40))
        a, b = split_seeds(seeds, split)
        assert a == tuple(range(15)) and b == tuple(range(15, 30))  # the tuning seed stays in half A
