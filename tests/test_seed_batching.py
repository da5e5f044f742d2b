"""Seed batching: S seeds in one job are S independent runs (magaisil.seeding, training/loop.py).

Each check compares a seed of a 3-seed batch with the solo run of that seed (the S = 1 case of the same
code), or two batches that differ in one seed only. With ``seed_batch_exact`` (the default) the comparison
is bitwise: the same process, the same kernels on the same shapes; the fast path
(``seed_batch_exact=false``) is only close.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from test_training_loop import (
    NOISY,
    assert_same_run,
    assert_same_tensors,
    client,
    history,
    inside,
    make_cfg,
    new_root,
)

from magaisil.config import validate_train
from magaisil.models import SeedMLP
from magaisil.rundir import batch_seeds, seed_configs
from magaisil.seeding import SeedAdam, clip_grad_norm_per_seed, only_seeds, seed_view
from magaisil.train import CONF_DIR, job_configs, train
from magaisil.training.checkpoint import load_checkpoint
from magaisil.training.loop import TrainingLoop
from magaisil.training.tracking import default_run_name

SEEDS = "seeds=[0,1,2]"


def loop_of(root: Path, name: str, *overrides: str) -> TrainingLoop:
    with inside(root):
        return TrainingLoop(job_configs(make_cfg(root, name, *overrides))[0])


def first_update(loop: TrainingLoop) -> tuple:
    """The first collector batch, then one discriminator and one PPO update on it, recording the gradients
    of each optimiser's first step."""
    algo = loop.algorithm
    grads: dict[str, list[torch.Tensor]] = {}
    for name in ("disc_optimizer", "policy_optimizer"):
        opt = getattr(algo, name)
        step = opt.step

        def record(active=None, opt=opt, step=step, name=name):
            grads.setdefault(name, [p.grad.clone() for p in opt.params])
            step(active)

        opt.step = record
    batch = next(iter(loop.collector)).clone()
    worth = [r.episodes_worth(batch.numel() // len(loop.runs)) for r in loop.runs]
    disc = algo.update_reward_model(batch, worth)
    algo.relabel(batch)
    ppo = algo.update_policy(batch, worth)
    loop.collector.shutdown()
    return batch, disc, ppo, grads


@pytest.mark.numerics
@pytest.mark.parametrize("exact", [True, False])
def test_seed_k_of_a_batch_starts_as_its_solo_run(tmp_path: Path, empty_db: Path, exact: bool) -> None:
    """The first batch and update: bitwise on the exact path, to 1e-5 on the fast one."""
    root = new_root(tmp_path, empty_db)
    flag = f"seed_batch_exact={str(exact).lower()}"
    batch_loop = loop_of(root, "batch", SEEDS, flag)
    batch, disc, ppo, grads = first_update(batch_loop)
    b = batch_loop.cfg.num_envs
    tol = {"atol": 0, "rtol": 0} if exact else {"atol": 1e-5, "rtol": 1e-5}
    for k in (0, 2):
        solo_loop = loop_of(root, f"solo{k}", f"seed={k}", flag)
        s_batch, s_disc, s_ppo, s_grads = first_update(solo_loop)
        mine = batch[k * b : (k + 1) * b]
        for g in ("leader", "follower"):
            assert torch.equal(mine.get((g, "observation")), s_batch.get((g, "observation")))
            assert torch.equal(mine.get((g, "action")), s_batch.get((g, "action")))
        for ours, theirs in ((disc[k], s_disc[0]), (ppo[k], s_ppo[0])):
            assert ours.keys() == theirs.keys()
            for key in ours:
                assert ours[key] == pytest.approx(theirs[key], abs=tol["atol"], rel=tol["rtol"]), key
        for name, stacked in grads.items():
            for g_batch, g_solo in zip(stacked, s_grads[name]):
                torch.testing.assert_close(seed_view(g_batch, 3)[k], g_solo, **tol)


def metric_histories(root: Path, run_id: str) -> dict[str, list[tuple[int, float]]]:
    """Every metric of an MLflow run but the wall-clock ones (time.*), as (step, value) points."""
    c = client(root)
    keys = [k for k in c.get_run(run_id).data.metrics if not k.startswith("time.")]
    return {k: history(c, run_id, k) for k in sorted(keys)}


@pytest.mark.numerics
def test_seed_k_of_a_batch_is_bitwise_its_solo_run(tmp_path: Path, empty_db: Path) -> None:
    """A whole short MAGAISIL run (pool swaps, BC on swap, a periodic checkpoint's reset): seed 1 of a batch
    and ``seed=1`` alone log the same MLflow metrics and end with the same checkpoint, bit for bit."""
    root = new_root(tmp_path, empty_db)
    with inside(root):
        batch = train(make_cfg(root, "batch", "seeds=[0,1]"))[1]
        solo = train(make_cfg(root, "solo", "seed=1"))[0]
    assert batch["seed"] == solo["seed"] == 1
    for key in ("episodes", "batches", "frames", "last50", "demo_returns", "initial_demo_returns"):
        assert batch[key] == solo[key], key
    ours, theirs = (
        metric_histories(root, batch["mlflow_run_id"]),
        metric_histories(root, solo["mlflow_run_id"]),
    )
    assert ours.keys() == theirs.keys() and len(ours) > 40
    assert any(k.startswith("pool.swap_new_return") for k in ours)  # a swap happened: every part moved
    for key in ours:
        assert ours[key] == theirs[key], key
    sa, sb = load_checkpoint(Path(batch["run_dir"])), load_checkpoint(Path(solo["run_dir"]))
    assert sa["history"] == sb["history"] and sa["end_reasons"] == sb["end_reasons"]
    assert_same_tensors(sa["store"], sb["store"], "store")
    assert_same_tensors(sa["env_generator"], sb["env_generator"], "env_generator")
    assert sa["desk"]["judge"] == sb["desk"]["judge"]
    parts = ("normalizers", "actors", "critics", "discriminators", "pool", "swaps", "sample_generator")
    for part in (*parts, "action_generator", "policy_optimizer", "disc_optimizer", "bc_optimizer"):
        assert_same_tensors(sa["algorithm"][part], sb["algorithm"][part], part)


def test_the_exact_path_is_per_seed_even_for_unshared_agents() -> None:
    """Unshared networks (one per agent) and a seed scope: seed k's outputs and gradients in a stack of 3
    equal a stack of 1 bitwise; the vmapped path is close only."""
    torch.manual_seed(0)
    x = torch.randn(3 * 37, 2, 7)  # 37 rows per seed (odd: no vector-width alignment), 2 agents

    def run(seeds: list[int], rows: torch.Tensor, exact: bool, scope: list[int] | None = None):
        net = SeedMLP(7, 5, 2, (64, 64), seeds=seeds, name="t", share=False, exact=exact)
        rows = rows.clone().requires_grad_(True)
        with only_seeds(scope) if scope else torch.enable_grad():
            y = net(rows)
        y.pow(2).sum().backward()
        return y.detach(), rows.grad, [p.grad for p in net.parameters()]

    y3, gx3, gp3 = run([4, 5, 6], x, True)
    y1, gx1, gp1 = run([5], x[37:74], True)
    assert torch.equal(y3[37:74], y1) and torch.equal(gx3[37:74], gx1)
    for a, b in zip(gp3, gp1):
        assert torch.equal(seed_view(a, 3)[1], b)
    ys, _, gps = run([4, 5, 6], x[37:74], True, scope=[1])  # the scope: seed 1's rows only
    assert torch.equal(ys, y1)
    assert all(float(seed_view(g, 3)[0].abs().sum()) == 0 for g in gps)  # the others got no gradient
    yf, _, _ = run([4, 5, 6], x, False)
    torch.testing.assert_close(yf[37:74], y1, atol=1e-5, rtol=1e-5)


def test_another_seeds_demonstrations_leave_a_seed_unchanged(tmp_path: Path, empty_db: Path) -> None:
    root = new_root(tmp_path, empty_db)
    states = []
    for name, perturb in (("plain", False), ("perturbed", True)):
        loop = loop_of(root, name, "seeds=[0,1]", "episodes=8")
        if perturb:  # seed 1's demonstrations: the same pairs with other actions
            store = loop.runs[1].store
            for g in store.groups:
                data = store.data(g).clone()
                data.set("action", (data.get("action") + 1) % loop.env.n_actions)
                store.replace(g, data, store.episode_returns(g))
        with inside(root):
            loop.run()
        states.append([load_checkpoint(r.run_dir)["algorithm"] for r in loop.runs])
    plain, perturbed = states
    for name in ("actors", "critics", "discriminators"):
        for key, value in plain[0][name].items():
            torch.testing.assert_close(perturbed[0][name][key], value, atol=1e-6, rtol=0)
    changed = [not torch.equal(v, perturbed[1]["actors"][k]) for k, v in plain[1]["actors"].items()]
    assert any(changed)  # seed 1 itself did learn something else


def test_kill_and_resume_of_a_seed_batch_is_exact(tmp_path: Path, empty_db: Path) -> None:
    """With disturbances on, so each seed's env stream must be restored too."""
    root = new_root(tmp_path, empty_db)
    with inside(root):
        full = train(make_cfg(root, "full", SEEDS, *NOISY))
        killed = train(make_cfg(root, "cut", SEEDS, *NOISY, "stop_after_batches=3"))
        assert {r["status"] for r in killed} == {"KILLED"}
        resumed = train(make_cfg(root, "cut", f"resume={root / 'cut'}"))
    assert [r["seed"] for r in resumed] == [0, 1, 2]
    for a, b in zip(full, resumed):
        assert b["status"] == "FINISHED"
        assert_same_run(root, a, root, b, f"cut/seed{a['seed']}")
        sa, sb = load_checkpoint(a["run_dir"]), load_checkpoint(b["run_dir"])
        assert_same_tensors(sa["algorithm"]["pool"], sb["algorithm"]["pool"], "pool")
        assert_same_tensors(dict(sa["algorithm"]["discriminators"]), dict(sb["algorithm"]["discriminators"]))
        assert sa["desk"]["judge"] == sb["desk"]["judge"]


def test_each_seed_writes_a_solo_runs_directory_config_and_mlflow_run(tmp_path: Path, empty_db: Path) -> None:
    root = new_root(tmp_path, empty_db)
    with inside(root):
        results = train(make_cfg(root, "batch", SEEDS))
    c = client(root)
    for seed, result in zip((0, 1, 2), results):
        run_dir = root / "batch" / f"seed{seed}"
        assert result["run_dir"] == str(run_dir) and (run_dir / "checkpoint.pt").is_file()
        saved = OmegaConf.load(run_dir / "config.yaml")
        assert saved.seed == seed and saved.seeds is None and saved.run_dir == str(run_dir)
        run = c.get_run(result["mlflow_run_id"])
        assert run.data.params["seed"] == str(seed) and run.data.params["seeds"] == "None"
        assert run.info.run_name == default_run_name(run_dir) and run.info.status == "FINISHED"
        assert run.info.run_name.endswith(f"/batch/seed{seed}")  # each seed its own name
        state = load_checkpoint(run_dir)
        assert state["config"]["seed"] == seed
        # a seed's checkpoint holds one seed's slice: the solo layout
        assert state["algorithm"]["normalizers"]["leader.mean"].shape == (1, 6)


def test_a_frozen_seed_no_longer_changes(tmp_path: Path, empty_db: Path) -> None:
    root = new_root(tmp_path, empty_db)
    loop = loop_of(root, "frozen", "seeds=[0,1]")
    algo = loop.algorithm
    algo.freeze(0)
    before = algo.seed_state_dict(0)
    other = algo.seed_state_dict(1)
    batch = next(iter(loop.collector)).clone()
    algo.update_reward_model(batch, [2.0, 2.0])
    algo.relabel(batch)
    algo.update_policy(batch, [2.0, 2.0])
    algo.behaviour_cloning(2)
    loop.collector.shutdown()
    after = algo.seed_state_dict(0)
    for name in ("actors", "critics", "discriminators"):
        assert_same_tensors(before[name], after[name], name)
        assert any(not torch.equal(v, algo.seed_state_dict(1)[name][k]) for k, v in other[name].items())
    assert algo.policy_optimizer.step_counts()[0] == 0 < algo.policy_optimizer.step_counts()[1]


def test_seed_adam_matches_torch_adam_per_seed_and_skips_masked_seeds() -> None:
    torch.manual_seed(0)
    solo = [torch.nn.Parameter(torch.randn(2, 3)) for _ in range(2)]  # seed-major with u = 2... per seed
    stacked = torch.nn.Parameter(torch.cat([solo[0].detach(), solo[1].detach()]))  # [S * 2, 3], S = 2
    ref = torch.optim.Adam([solo[0]], lr=0.01)
    ours = SeedAdam([stacked], n_seeds=2, lr=0.01)
    frozen = stacked.detach()[2:].clone()
    for _ in range(5):
        grad = torch.randn(2, 3)
        solo[0].grad = grad.clone()
        ref.step()
        stacked.grad = torch.cat([grad, torch.randn(2, 3)])
        ours.step([True, False])
    torch.testing.assert_close(stacked.detach()[:2], solo[0].detach(), atol=1e-6, rtol=1e-6)
    assert torch.equal(stacked.detach()[2:], frozen)
    assert ours.step_counts() == [5, 0]


def test_seed_adam_in_place_path_is_bitwise_the_masked_path() -> None:
    """All seeds active takes the in-place path; a seed's update there equals its update under a mask."""
    torch.manual_seed(1)
    start = torch.randn(4, 3, 5)
    fast, masked = (torch.nn.Parameter(start.clone()) for _ in range(2))
    opt_fast, opt_masked = SeedAdam([fast], n_seeds=2, lr=0.003), SeedAdam([masked], n_seeds=2, lr=0.003)
    for _ in range(7):
        grad = torch.randn(4, 3, 5)
        fast.grad, masked.grad = grad.clone(), grad.clone()
        opt_fast.step()
        opt_masked.step([True, False])
    assert torch.equal(fast.detach()[:2], masked.detach()[:2])
    assert torch.equal(opt_fast.exp_avg[0][:2], opt_masked.exp_avg[0][:2])
    assert torch.equal(opt_fast.exp_avg_sq[0][:2], opt_masked.exp_avg_sq[0][:2])
    assert torch.equal(masked.detach()[2:], start[2:])


def test_gradient_clipping_is_per_seed() -> None:
    p = torch.nn.Parameter(torch.zeros(2, 4))
    p.grad = torch.tensor([[3.0, 4.0, 0.0, 0.0], [0.3, 0.4, 0.0, 0.0]])
    norms = clip_grad_norm_per_seed([p], max_norm=1.0, n_seeds=2)
    assert norms.tolist() == pytest.approx([5.0, 0.5])
    assert p.grad[0].norm().item() == pytest.approx(1.0, rel=1e-5)  # clipped
    assert p.grad[1].tolist() == pytest.approx([0.3, 0.4, 0.0, 0.0])  # below the limit: untouched


def test_a_person_judge_cannot_judge_a_seed_batch() -> None:
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("train", overrides=["seeds=[0,1]", "trainer=console"])
    with pytest.raises(ValueError, match="seeds: a batch of 2 seeds needs trainer=simulated"):
        validate_train(OmegaConf.to_object(cfg))
    with pytest.raises(ValueError, match="seeds must be a non-empty list of distinct ints"):
        validate_train(
            OmegaConf.to_object(OmegaConf.merge(cfg, {"seeds": [1, 1], "trainer": {"name": "simulated"}}))
        )


def test_seed_is_sugar_for_a_batch_of_one_and_never_disagrees_with_seeds() -> None:
    """One field: ``seed=3`` is the batch ``[3]``, ``seeds=[10,11]`` sets ``seed`` to its first; a seed given
    against seeds is refused in one line (it was ignored). The recorder and the evaluator run one seed, so a
    ``seeds=`` there is an unknown key, not a setting that does nothing."""
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        solo, batch = compose("train", overrides=["seed=3"]), compose("train", overrides=["seeds=[10,11]"])
        both = compose("train", overrides=["seed=3", "seeds=[10,11]"])
        agree = compose("train", overrides=["seed=10", "seeds=[10,11]"])
        for app in ("demos_app", "evaluate"):
            with pytest.raises(Exception, match="seeds"):
                compose(app, overrides=["seeds=[0,1]"])
    assert batch_seeds(solo) == [3] and batch_seeds(batch) == [10, 11] and batch.seed == 10
    assert [(c.seed, c.seeds) for c in seed_configs(batch)] == [(10, None), (11, None)]
    assert str(seed_configs(batch)[1].run_dir).endswith("/seed11")  # each seed's run dir, as its solo run's
    validate_train(OmegaConf.to_object(agree))
    with pytest.raises(ValueError, match=r"^seed=3 and seeds=\[10, 11\] disagree: give a batch as seeds="):
        validate_train(OmegaConf.to_object(both))


def test_seed_batch_exact_is_a_validated_bool_recorded_in_the_config() -> None:
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        assert compose("train").seed_batch_exact is True  # the exact path is the default
        fast = compose("train", overrides=["seed_batch_exact=false"])
        assert fast.seed_batch_exact is False  # what config.yaml and the MLflow params record
        with pytest.raises(Exception, match="seed_batch_exact"):
            compose("train", overrides=["seed_batch_exact=maybe"])
