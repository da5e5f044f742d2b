"""Config validation: typos and bad values fail before anything runs, naming the field; paper defaults."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import DictConfig, OmegaConf

from magaisil.config import TrainConfig, validate_train
from magaisil.train import CONF_DIR

ALGOS = ("magaisil", "magail", "gasil", "bc", "filtered_bc", "ippo")


def compose_train(*overrides: str) -> DictConfig:
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        return compose("train", overrides=list(overrides))


def validated(*overrides: str) -> TrainConfig:
    cfg = OmegaConf.to_object(compose_train(*overrides))
    assert isinstance(cfg, TrainConfig)
    validate_train(cfg)
    return cfg


def composition_error(*overrides: str) -> str:
    """Hydra's message plus its cause's (the cause names the schema and the full key)."""
    with pytest.raises(ConfigCompositionException) as info:
        compose_train(*overrides)
    return f"{info.value} | {info.value.__cause__}"


def test_unknown_key_is_rejected_naming_it() -> None:
    message = composition_error("algo.ppo.gama=0.9")
    assert "algo.ppo.gama" in message
    assert "Key 'gama' not in 'PPOConfig'" in message


def test_unknown_top_level_key_is_rejected() -> None:
    assert "Key 'episode' not in 'TrainConfig'" in composition_error("episode=10")


def test_wrong_type_is_rejected_naming_the_field() -> None:
    message = composition_error("episodes=abc")
    assert "episodes" in message
    assert "could not be converted to Integer" in message


def test_wrong_nested_type_is_rejected() -> None:
    message = composition_error("algo.discriminator.batch_size=1.5")
    assert "algo.discriminator.batch_size" in message


@pytest.mark.parametrize(
    ("overrides", "field", "detail"),
    [
        (["num_envs=0"], "num_envs", "must be > 0, got 0"),
        (["episodes=-5"], "episodes", "must be > 0, got -5"),
        (["rollout_steps=0"], "rollout_steps", "must be > 0"),
        (["plot_every=-1"], "plot_every", "must be >= 0"),
        (["plot_dpi=0"], "plot_dpi", "must be > 0, got 0"),
        (["stop_after_batches=0"], "stop_after_batches", "must be > 0"),
        (["model.hidden=[64,0]"], "model.hidden", "positive layer sizes"),
        (["device=tpu"], "device", "got 'tpu'"),
        (["algo.ppo.gamma=1.5"], "algo.ppo.gamma", "must be in (0, 1], got 1.5"),
        (["algo.ppo.lmbda=-0.1"], "algo.ppo.lmbda", "must be in [0, 1]"),
        (["algo.ppo.clip_epsilon=-1"], "algo.ppo.clip_epsilon", "must be in (0, 1), got -1.0"),
        (["algo.ppo.clip_epsilon=1"], "algo.ppo.clip_epsilon", "must be in (0, 1)"),
        (["algo.ppo.lr=0"], "algo.ppo.lr", "must be > 0"),
        (["algo.ppo.entropy_coeff=-0.1"], "algo.ppo.entropy_coeff", "must be >= 0"),
        (["algo.ppo.critic_coeff=0"], "algo.ppo.critic_coeff", "must be > 0"),
        (["algo.ppo.max_grad_norm=0"], "algo.ppo.max_grad_norm", "must be > 0"),
        (["algo.ppo.reward_scale=0"], "algo.ppo.reward_scale", "must be > 0"),
        (["algo.ppo.updates_per_episode=-1"], "algo.ppo.updates_per_episode", "must be >= 0"),
        (["algo.discriminator.lr=-1"], "algo.discriminator.lr", "must be > 0"),
        (["algo.discriminator.batch_size=0"], "algo.discriminator.batch_size", "must be > 0"),
        (["algo.discriminator.updates_per_episode=-2"], "algo.discriminator.updates_per_episode", ">= 0"),
        (["algo.discriminator.gradient_penalty=-1"], "algo.discriminator.gradient_penalty", ">= 0"),
        (["algo.discriminator.hidden=[]"], "algo.discriminator.hidden", "positive layer sizes"),
        (["algo.bc_lr=0"], "algo.bc_lr", "must be > 0"),
        (["algo.bc_batch_size=0"], "algo.bc_batch_size", "must be > 0"),
        (["algo.bc_warmstart_steps=-1"], "algo.bc_warmstart_steps", "must be >= 0"),
        (["algo.bc_on_swap_steps=-1"], "algo.bc_on_swap_steps", "must be >= 0"),
        (["algo.pool_capacity=0"], "algo.pool_capacity", "must be > 0"),
        (["algo=gasil", "algo.top_k=0"], "algo.top_k", "must be > 0"),
        (["algo=bc", "algo.updates_per_episode=0"], "algo.updates_per_episode", "must be > 0"),
        (["algo=filtered_bc", "algo.pool_capacity=-3"], "algo.pool_capacity", "must be > 0"),
    ],
)
def test_bad_values_name_the_field(overrides: list[str], field: str, detail: str) -> None:
    with pytest.raises(ValueError) as info:
        validated(*overrides)
    assert field in str(info.value)
    assert detail in str(info.value)


@pytest.mark.parametrize(
    ("algo", "key", "schema"),
    [
        ("ippo", "pool_capacity", "IppoConfig"),
        ("ippo", "bc_warmstart_steps", "IppoConfig"),
        ("ippo", "discriminator.lr", "IppoConfig"),
        ("bc", "ppo.lr", "BcConfig"),
        ("filtered_bc", "discriminator.lr", "FilteredBcConfig"),
        ("magail", "pool_capacity", "MagailConfig"),
        ("magaisil", "top_k", "MagaisilConfig"),
        ("magaisil", "reward", "MagaisilConfig"),
        ("magaisil", "self_imitation", "MagaisilConfig"),
    ],
)
def test_a_key_the_algorithm_does_not_have_fails_naming_it(algo: str, key: str, schema: str) -> None:
    message = composition_error(f"algo={algo}", f"algo.{key}=1")
    assert f"algo.{key}" in message
    assert f"not in '{schema}'" in message


@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.parametrize("demos", ["optimal", "suboptimal"])
def test_every_algorithm_composes_with_both_demo_sets(algo: str, demos: str) -> None:
    cfg = validated(f"algo={algo}", f"demos={demos}")
    assert cfg.algo.name == algo
    assert cfg.demos.name == demos
    assert cfg.label == f"{algo}-{demos}"


def test_each_schema_is_bound_to_its_algorithm_class() -> None:
    from magaisil.algorithms import ALGORITHMS
    from magaisil.config import ALGO_SCHEMAS

    assert set(ALGORITHMS) == set(ALGO_SCHEMAS) == set(ALGOS)
    for name, cls in ALGORITHMS.items():
        assert cls.config_class is ALGO_SCHEMAS[name], name
        assert type(validated(f"algo={name}").algo) is ALGO_SCHEMAS[name]


def test_the_faithful_algorithms_clone_no_behaviour_and_the_variants_do() -> None:
    for algo in ("magail", "magaisil", "gasil"):
        a = validated(f"algo={algo}").algo
        assert (a.bc_warmstart_steps, a.bc_on_swap_steps) == (0, 0), algo
        assert a.discriminator.gradient_penalty == 0.0
    assist = validated("+variant=bc_assist")
    assert (assist.algo.bc_warmstart_steps, assist.algo.bc_on_swap_steps) == (2000, 300)
    assert assist.algo.discriminator.gradient_penalty == 1.0
    assert assist.algo.ppo.lr == 0.0001
    assert assist.label == "magaisil_bc_assist-suboptimal"
    warm = validated("+variant=bc_warmstart")
    assert (warm.algo.bc_warmstart_steps, warm.algo.bc_on_swap_steps) == (2000, 0)
    assert warm.algo.ppo.lr == validated().algo.ppo.lr
    assert "bc_warmstart_steps" not in compose_train("algo=ippo").algo
    with pytest.raises(ConfigCompositionException):
        compose_train("algo=ippo", "+variant=bc_assist")


def test_experiment_rows_have_distinct_labels() -> None:
    from pathlib import Path

    combos = sorted(p.stem for p in (Path(CONF_DIR) / "combo").glob("*.yaml"))
    labels = [validated(f"+combo={c}").label for c in combos]
    assert len(set(labels)) == len(labels) == len(combos)
    assert validated("+combo=magaisil_suboptimal_eps025").trainer["epsilon"] == 0.25
    assert validated("+combo=magaisil_suboptimal_stochastic").trainer["beta"] == 0.1


def test_paper_values_are_the_defaults() -> None:
    cfg = validated()
    ppo, disc = cfg.algo.ppo, cfg.algo.discriminator
    assert cfg.algo.name == "magaisil"
    assert cfg.demos.name == "suboptimal"
    assert cfg.task["name"] == "task1"
    assert ppo.gamma == 0.99
    assert ppo.clip_epsilon == 0.09
    assert ppo.lmbda == 1.0
    assert ppo.updates_per_episode == 9
    assert disc.updates_per_episode == 3
    assert disc.batch_size == 256
    assert cfg.algo.pool_capacity == 2000
    assert cfg.episodes == 1000


def test_schema_types_are_enforced_on_values() -> None:
    cfg = compose_train("episodes=12", "algo.ppo.gamma=0.9", "progress=false")
    assert cfg.episodes == 12 and isinstance(cfg.episodes, int)
    assert cfg.algo.ppo.gamma == pytest.approx(0.9)
    assert cfg.progress is False


# ----------------------------------------------------------------------- closed schemas, devices


@pytest.mark.parametrize(
    ("override", "line"),
    [
        ("+algo.ppo.lrr=1", "unknown key algo.ppo.lrr (close matches: lr)"),
        ("+algo.discriminator.hiden=[8]", "unknown key algo.discriminator.hiden (close matches: hidden)"),
        ("+model.share_follower=false", "unknown key model.share_follower (close matches: share_followers)"),
        ("+episode=10", "unknown key episode (close matches: episodes)"),
    ],
)
def test_a_key_given_with_plus_fails_as_without_it(override: str, line: str) -> None:
    """Hydra lets ``+key=value`` into a structured config; the schema is closed, so it fails in the check,
    naming the key and its close matches (difflib), as the same key without ``+`` fails in composition."""
    with pytest.raises(ValueError) as info:
        validated(override)
    assert str(info.value) == line
    from magaisil.cli import closed_schema_error

    with pytest.raises(ConfigCompositionException) as composed:
        compose_train(override.lstrip("+"))
    assert str(closed_schema_error(composed.value)) == line


def test_an_unknown_key_without_close_matches_lists_the_keys() -> None:
    with pytest.raises(ValueError) as info:
        validated("+algo.ppo.zzz=1")
    assert str(info.value) == (
        "unknown key algo.ppo.zzz (algo.ppo has clip_epsilon, critic_coeff, entropy_anneal_from, "
        "entropy_coeff, entropy_coeff_final, gamma, lmbda, lr, max_grad_norm, normalize_advantage, "
        "reward_scale, updates_per_episode)"
    )


@pytest.mark.parametrize(
    "overrides",
    [
        ["+variant=bc_assist"],
        ["+variant=bc_warmstart"],
        ["+combo=magaisil_suboptimal_eps025"],
        ["+experiment=paper", "run_dir=outputs/x"],
        ["+experiment=workload", "run_dir=outputs/x"],
    ],
)
def test_group_appends_pass_the_closed_schema(overrides: list[str]) -> None:
    from magaisil.config import validate_app

    validate_app(compose_train(*overrides))


@pytest.mark.parametrize("preset", ["paper_claims", "paper_claims_full"])
def test_the_claims_preset_sweeps_three_seed_batches_per_row_into_their_own_dirs(preset: str) -> None:
    """conf/experiment/paper_claims.yaml: 4 rows x 3 ten-seed jobs; each job's subdir names its
    first seed (``seed`` follows ``seeds``): no two jobs share a directory, and each row holds seeds 0-29."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from magaisil.config import validate_app

    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        params = compose("train", overrides=[f"+experiment={preset}"], return_hydra_config=True).hydra.sweeper
        sweeps = OverridesParser.create().parse_overrides([f"{k}={v}" for k, v in params.params.items()])
        combos, batches = (
            [str(v) if k == 0 else list(v) for v in o.sweep_iterator()] for k, o in enumerate(sweeps)
        )
        jobs = {}
        for combo in combos:
            for batch in batches:
                over = [f"+experiment={preset}", f"+combo={combo}", f"seeds={batch}", "run_dir=outputs/x"]
                cfg = compose("train", overrides=over, return_hydra_config=True)
                jobs[str(cfg.hydra.sweep.subdir)] = (str(cfg.label), list(cfg.seeds), int(cfg.episodes))
                cfg = compose("train", overrides=over)
                validate_app(cfg)
    # four rows x (three 10-seed batches of the main sample + the held-out seeds 30-39 as a batch)
    assert len(jobs) == 16 and "task1/magaisil-suboptimal/seeds30" in jobs
    for label in {label for label, _, _ in jobs.values()}:
        assert sorted(s for lab, seeds, _ in jobs.values() if lab == label for s in seeds) == list(range(40))
    assert {e for _, _, e in jobs.values()} == {1500 if preset.endswith("full") else 1000}


def test_the_demos_and_evaluate_schemas_are_closed_and_checked() -> None:
    from magaisil.config import validate_app

    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        demos = compose("demos_app", overrides=["+episodes_=3"])
        evaluate = compose("evaluate", overrides=["checkpoint=x", "+greedyy=false"])
        no_episodes = compose("demos_app", overrides=["episodes=0"])
    with pytest.raises(ValueError, match=r"^unknown key episodes_ \(close matches: episodes\)$"):
        validate_app(demos)
    with pytest.raises(ValueError, match=r"^unknown key greedyy \(close matches: greedy\)$"):
        validate_app(evaluate)
    with pytest.raises(ValueError, match=r"^episodes must be > 0, got 0$"):
        validate_app(no_episodes)


def test_a_cuda_device_is_checked_against_this_torch_and_this_machine(monkeypatch) -> None:
    import torch

    from magaisil import checks
    from magaisil.checks import check_device, torch_build

    assert torch_build() == (torch.__version__, torch.version.cuda)  # read without importing torch
    check_device("cpu")
    with pytest.raises(ValueError, match=r"^device must be 'cpu', 'cuda' or 'cuda:N', got 'cuda:x'$"):
        check_device("cuda:x")
    monkeypatch.setattr(checks, "torch_build", lambda: ("2.13.0+cpu", None))
    with pytest.raises(
        ValueError, match=r"^device=cuda: this torch \(2\.13\.0\+cpu\) is built without CUDA; "
    ):
        check_device("cuda")
    monkeypatch.setattr(checks, "torch_build", lambda: ("2.13.0+cu130", "13.0"))
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 0)
    with pytest.raises(
        ValueError, match=r"^device=cuda:0: torch 2\.13\.0\+cu130 \(CUDA 13\.0\) sees no GPU here"
    ):
        check_device("cuda:0")
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    check_device("cuda")
    check_device("cuda:1")
    with pytest.raises(ValueError, match=r"^device=cuda:2: 2 GPU\(s\) visible here, so cuda:0 to cuda:1$"):
        check_device("cuda:2")


@pytest.mark.skipif(not __import__("torch").cuda.is_available(), reason="needs a CUDA device")
def test_cuda_passes_the_check_where_a_gpu_is() -> None:
    validated("device=cuda")
    validated("device=cuda:0")
