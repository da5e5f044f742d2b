"""Record demonstrations: ``python -m magaisil.demos task=task1 expert=suboptimal episodes=10``.

Writes the demonstration store (``outputs/datasets/<name>.pt``), a few reference episodes with positions
for plots (``..._episodes.npz``) and PNG plots beside them (``..._plots/``): each recording's files live
together, and none of them is replaced without ``overwrite=true``. The name says what the store holds, as a
run dir does (:func:`magaisil.data.names.dataset_name`): ``task1_suboptimal`` for the default world,
``task1_suboptimal_manoeuvring`` for ``env=manoeuvring`` (with its retuned experts:
``expert=optimal_manoeuvring``), ``task1_suboptimal-2followers`` for ``env.num_followers=2``; the store
also records its dynamics and formation, and training refuses a store of another world than its run's, in
one line naming both. All six shipped datasets in ``datasets/``: ``make demos`` (``out=datasets/...``;
an existing store is only replaced with ``overwrite=true``). A task file of your own:
``--config-dir DIR task=NAME`` for ``DIR/task/NAME.yaml``.

Which store a training run uses (:func:`locate_store`): ``demos.path`` when given; else **the user's
recording** under ``outputs/datasets/`` with the run's dataset name, **before** the shipped one of that
name in ``datasets/``. A user who re-records ``task1_suboptimal`` means it to be used; the run says so in a
log line naming the shipped file it stands in for (``demos.path=datasets/...`` goes back to that one), and
its ``config.yaml`` records the file as ``demos.path``, so a resume keeps it.
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import hydra
import numpy as np
from omegaconf import DictConfig, OmegaConf

from magaisil.cli import job, quiet_libraries, run_app
from magaisil.config import register_configs, validate_app
from magaisil.data.names import dataset_name, record_command
from magaisil.rundir import refuse_existing_output

register_configs()
USER_DATASETS = Path("outputs") / "datasets"  # where a user's recordings go (conf/demos_app.yaml: out)
log = logging.getLogger(__name__)
_ANNOUNCED: set[Path] = set()  # the user's recordings this process has said it trains on


def locate_store(cfg: DictConfig) -> Path | None:
    """The demonstration store a training run of ``cfg`` uses: ``demos.path``, else the user's recording
    of the run's dataset name (:data:`USER_DATASETS`), else the shipped one (None: the default path the
    job builds). Checked here, before any run dir exists: a missing store names the command that records
    it, a store of another task, vehicle model or formation is refused naming both."""
    from magaisil.data.demofile import read_demo_file
    from magaisil.data.demos import demo_dynamics, demo_paths

    task, demos, followers = cfg.task.name, cfg.demos.name, int(cfg.env.num_followers)
    dynamics = demo_dynamics(cfg.env.dynamics.model, cfg.demos.get("dynamics"))
    shipped = demo_paths(task, demos, None, dynamics, followers)[0]
    user = demo_paths(task, demos, None, dynamics, followers, root=USER_DATASETS)[0]
    if cfg.demos.path:
        chosen = Path(cfg.demos.path)
    else:
        chosen = next((p for p in (user, shipped) if p.is_file()), user)
    if not chosen.is_file():
        stores = [p for d in (shipped.parent, USER_DATASETS) for p in sorted(d.glob("*.pt"))]
        raise FileNotFoundError(
            f"demos: no {demos} demonstrations for {task} at {cfg.demos.path or f'{user} or {shipped}'}: "
            f"`{record_command(task, demos, dynamics, followers)}` records them (into {user}); "
            f"demonstration files here: {', '.join(str(p) for p in stores) or 'none'}"
        )
    read_demo_file(chosen, {"task": task, "dynamics": dynamics, "num_followers": followers})
    if chosen == user and shipped.is_file() and not cfg.demos.path and user.resolve() not in _ANNOUNCED:
        _ANNOUNCED.add(user.resolve())  # once a process: Hydra's callback and the job both locate it
        log.info(
            "demos: your recording %s, not the shipped %s (demos.path=%s for that)", user, shipped, shipped
        )
    return None if chosen == demo_paths(task, demos, None, dynamics)[0] else chosen


def plots_dir(store_path: Path) -> Path:
    """Where a recording's plots go: beside its store (``<store name>_plots/``), so that a second recording
    never writes into the first one's plots, and the store's ``overwrite`` covers them too."""
    return store_path.with_name(f"{store_path.stem}_plots")


def record(cfg: DictConfig) -> dict[str, float]:
    validate_app(cfg)  # values (episodes >= 1, ...) in a second, not after torch and the world have loaded
    # torch, the world and matplotlib load when a job runs, so that a config error prints at once
    from magaisil.data.demos import DemoStore, demo_paths
    from magaisil.data.episode import save_episodes
    from magaisil.data.record import record_episodes
    from magaisil.envs.config import env_config
    from magaisil.envs.core import FOLLOWER_OBS, LEADER_OBS
    from magaisil.envs.experts import ExpertConfig
    from magaisil.envs.geometry import task_from_dict
    from magaisil.plotting import plot_episode_panel, plot_trajectories, save_figure

    task = task_from_dict(OmegaConf.to_container(cfg.task, resolve=True), f"task {cfg.task.name}")
    expert: ExpertConfig = OmegaConf.to_object(
        OmegaConf.merge(OmegaConf.structured(ExpertConfig), cfg.expert)
    )
    env_overrides = OmegaConf.to_container(cfg.env, resolve=True)
    world = env_config(env_overrides)
    dynamics, followers = world.dynamics.model, world.num_followers
    default = USER_DATASETS / f"{dataset_name(task.name, expert.name, dynamics, followers)}.pt"
    store_path, episodes_path = demo_paths(task.name, expert.name, cfg.out or default)
    out_dir = plots_dir(store_path)
    for path in (store_path, episodes_path, out_dir):  # before minutes of recording
        refuse_existing_output(path, "out", cfg.overwrite)
    episodes, success_rate = record_episodes(
        task,
        expert,
        cfg.episodes,
        num_envs=cfg.num_envs,
        seed=cfg.seed,
        device=cfg.device,
        successful_only=True,
        **env_overrides,
    )
    store = DemoStore.from_episodes(
        episodes,
        task=task.name,
        expert=expert.name,
        obs_dims={"leader": LEADER_OBS, "follower": FOLLOWER_OBS},
    )
    store.metadata["expert_success_rate"] = success_rate
    store.metadata["dynamics"] = dynamics  # training refuses demonstrations of another model unless asked
    store.metadata["num_followers"] = followers  # ... and of another formation
    store.save(store_path)
    save_episodes(episodes_path, episodes[: max(1, cfg.plots)])
    shutil.rmtree(out_dir, ignore_errors=True)  # overwrite=true: an earlier recording's plots go with it
    if cfg.plots:
        save_figure(
            plot_trajectories(task, episodes[: cfg.plots], title=f"{task.name}: {expert.name} expert"),
            out_dir / "trajectories.png",
        )
        for ep in episodes[: cfg.plots]:
            save_figure(plot_episode_panel(task, ep), out_dir / f"episode_{ep.episode:03d}.png")
    returns = {g: store.mean_episode_return(g) for g in store.groups}
    lengths = [ep.length for ep in episodes]
    shipped = demo_paths(task.name, expert.name, None, dynamics, followers)[0]
    stands_in = store_path == default and shipped.is_file()  # training takes it before the shipped one
    print(
        f"{task.name} {expert.name}: {len(episodes)} completed episodes (expert success rate "
        f"{success_rate:.0%}), mean length {np.mean(lengths):.0f} steps, "
        f"mean eval return leader {returns['leader']:.1f} follower {returns['follower']:.1f}\n"
        f"  store: {store_path}\n"
        + (f"  training uses it, not the shipped {shipped} (demos.path=... for that)\n" if stands_in else "")
        + (f"  plots: {out_dir}" if cfg.plots else "  plots: none (plots=0)")
    )
    return returns


@hydra.main(
    config_path=str(Path(__file__).resolve().parents[1] / "conf"), config_name="demos_app", version_base="1.3"
)
@job
def main(cfg: DictConfig) -> None:
    quiet_libraries()
    record(cfg)


if __name__ == "__main__":
    run_app(main, "magaisil.demos")
