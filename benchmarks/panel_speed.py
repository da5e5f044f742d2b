"""Rendering time of the episode panel (magaisil.plotting.plot_episode_panel + save_figure), per task and dpi.

    python benchmarks/panel_speed.py            # Tasks I-III, 150 and 100 dpi, 5 repeats each

The training loop saves one panel every ``plot_every`` episodes for each seed (``plot_dpi``), and every offer
a person judges is one (150 dpi). Prints the mean seconds a panel; it measures, it never asserts.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--dpi", default="150,100", help="comma-separated resolutions (default 150,100)")
    args = parser.parse_args(argv)
    from magaisil.data.episode import load_episodes
    from magaisil.envs.geometry import load_task
    from magaisil.plotting import plot_episode_panel, save_figure

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "panel.png"
        for name in ("task1", "task2", "task3"):
            task = load_task(name)
            reference, episode = load_episodes(REPO / "datasets" / f"{name}_suboptimal_episodes.npz")[:2]
            save_figure(plot_episode_panel(task, episode, reference=reference), out)  # fonts, caches
            cells = []
            for dpi in (int(d) for d in args.dpi.split(",")):
                t = time.perf_counter()
                for _ in range(args.repeats):
                    save_figure(plot_episode_panel(task, episode, reference=reference), out, dpi=dpi)
                cells.append(f"{dpi} dpi {(time.perf_counter() - t) / args.repeats:.3f} s")
            print(
                f"{name}: " + ", ".join(cells) + f" a panel ({out.stat().st_size // 1024} kB at the last dpi)"
            )


if __name__ == "__main__":
    sys.path.insert(0, str(REPO))
    main()
