"""Every figure of the project: trajectories, the paper's time series and learning curves.

Training, evaluation, the human trainer's review page and reports all draw through this package, so an
episode looks the same wherever it is judged. By concern: :mod:`.trajectories` and :mod:`.series` (episode
figures), :mod:`.curves` (learning curves), :mod:`.pipe` (the task drawing and guide values, shared with the
env frame renderer :mod:`magaisil.envs.render`), :mod:`.stats` and :mod:`.common` (conventions, saving).
"""

from magaisil.plotting.common import DEFAULT_DPI, save_figure
from magaisil.plotting.curves import plot_learning_curves
from magaisil.plotting.series import QUANTITIES, plot_episode_panel, plot_time_series
from magaisil.plotting.stats import mean_confidence_interval, moving_average
from magaisil.plotting.trajectories import plot_trajectories

__all__ = [
    "DEFAULT_DPI",
    "QUANTITIES",
    "mean_confidence_interval",
    "moving_average",
    "plot_episode_panel",
    "plot_learning_curves",
    "plot_time_series",
    "plot_trajectories",
    "save_figure",
]
