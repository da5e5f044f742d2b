"""Record demonstrations: ``python -m magaisil.demos task=task1 expert=suboptimal episodes=10``.

Writes the demonstration store (``outputs/datasets/<task>_<expert>.pt``; the six shipped ones in
``datasets/`` are re-recorded by ``make demos``), a few reference episodes with
positions for plots (``..._episodes.npz``) and PNG plots beside them (``..._plots/``): each recording's
files live together, and none of them is replaced without ``overwrite=true``. All six shipped
datasets: ``make demos`` (``out=datasets/...``; an existing store is only replaced with
``overwrite=true``). A task file of your own:
``--config-dir DIR task=NAME`` for ``DIR/task/NAME.yaml``. The manoeuvring vehicle's, with its retuned
experts: ``python -m magaisil.demos env=manoeuvring expert=optimal_manoeuvring`` (the file name ends in
``_manoeuvring``; the store records the dynamics that made it).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import hydra
import numpy as np
from omegaconf import DictConfig, OmegaConf

from magaisil.cli import job, quiet_libraries, run_app
from magaisil.config import register_configs, validate_app
from magaisil.rundir import refuse_existing_output

register_configs()
USER_DATASETS = Path("outputs") / "datasets"  # where a user's recordings go (conf/demos_app.yaml: out)


def locate_store(task_name: str, demos_name: str, path: str | None) -> Path | None:
    """The demonstration store a training run uses: ``path``, else the shipped one (None), else a user's
    recording under :data:`USER_DATASETS`; missing, the error names the command that records it."""
    from magaisil.data.demos import demo_paths

    shipped = demo_paths(task_name, demos_name)[0]
    user = USER_DATASETS / shipped.name
    if path and Path(path).is_file() or not path and shipped.is_file():
        return None
    if not path and user.is_file():
        return user
    stores = [p for d in (shipped.parent, USER_DATASETS) for p in sorted(d.glob("*.pt"))]
    raise FileNotFoundError(
        f"demos: no {demos_name} demonstrations for {task_name} at {path or f'{shipped} or {user}'}: "
        f"`python -m magaisil.demos task={task_name} expert={demos_name}` records them (into {user}); "
        f"demonstration files here: {', '.join(str(p) for p in stores) or 'none'}"
    )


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
    dynamics = env_config(env_overrides).dynamics.model
    store_path, episodes_path = demo_paths(task.name, expert.name, cfg.out, dynamics)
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
    print(
        f"{task.name} {expert.name}: {len(episodes)} completed episodes (expert success rate "
        f"{success_rate:.0%}), mean length {np.mean(lengths):.0f} steps, "
        f"mean eval return leader {returns['leader']:.1f} follower {returns['follower']:.1f}\n"
        f"  store: {store_path}\n" + (f"  plots: {out_dir}" if cfg.plots else "  plots: none (plots=0)")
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
