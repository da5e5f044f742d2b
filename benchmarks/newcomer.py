"""A newcomer's pass through the README: its set-up and everyday commands, in order, each with a tiny budget,
in a temporary copy of the repository (the tracked files and the working tree's untracked ones), so nothing
lands in this checkout's outputs/.

    python benchmarks/newcomer.py            # the whole pass (~5-10 min on a busy 2-core machine)
    python benchmarks/newcomer.py --keep     # and keep the copy, to look at what each command wrote
    python benchmarks/newcomer.py --copy DIR --start 5   # go on in a kept copy from step 5

Each step is the README's command with a tiny budget added; it checks the exit code and the first line
of the command's output (stdout and stderr together, as a terminal shows them). Where following the README
in order makes a command refuse (a run dir that an earlier command filled), the step expects the refusal
and the next step takes the way on that the refusal names. Not run: ``hydra/launcher=slurm`` (no cluster),
``make benchmark`` and ``make experiment`` (minutes to hours whatever the budget). It prints one line per
step and exits 1 when a step did not do what it should; tests/test_newcomer.py runs the steps marked
``suite``.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# What makes a run tiny: four episodes, a small batch, no trajectory plots (matplotlib is the slow part).
TINY = "episodes=4 num_envs=4 rollout_steps=16 progress=false plot_every=0"
# ... and the algorithm-specific parts of a tiny run (not every algorithm has them: MAGAIL has no pool).
SMALL_D = "algo.discriminator.batch_size=64"
LOG = r"\[[\d\-: ,]+\]\[__main__\]\[INFO\] - "  # the training app's log prefix: [time][__main__][INFO] -


@dataclass(frozen=True)
class Step:
    """One README command: ``cmd`` (a shell line, run in the copy with the copy's package), the exit code
    it must end with and a regex its first output line must match from the start."""

    cmd: str
    rc: int
    first: str
    suite: bool = False  # also run by tests/test_newcomer.py (the representative subset)


PY = "$PY"  # the README's .venv/bin/python: here the interpreter running this pass
STEPS = (
    Step(f'make -s train TRAIN_ARGS="{TINY} {SMALL_D}"', 0, LOG + r"FINISHED after \d+ episodes", suite=True),
    Step(
        f"{PY} -m magaisil.train task=task1 algo=magaisil demos=suboptimal seed=0 {TINY} {SMALL_D}",
        0,
        LOG + r"FINISHED after \d+ episodes .* Run dir outputs/runs/task1/magaisil-suboptimal/seed0,",
    ),
    Step(
        f"{PY} -m magaisil.train +variant=bc_assist {TINY} {SMALL_D} algo.bc_warmstart_steps=20 "
        "algo.bc_on_swap_steps=0",
        0,
        LOG
        + r"FINISHED after \d+ episodes .* Run dir outputs/runs/task1/magaisil_bc_assist-suboptimal/seed0,",
    ),
    # The local sweep as the README gives it: its magaisil-suboptimal seed-0 job would reuse the run dir of
    # the first job, so it refuses, naming the override that gives each job its own directory ...
    Step(
        f"{PY} -m magaisil.train --multirun hydra/launcher=parallel algo=magaisil,magail demos=suboptimal "
        f"seed=0 {TINY} {SMALL_D}",
        1,
        r"magaisil\.train: error: 1 of this sweep's 2 jobs would reuse run dirs .* "
        r"run_dir='\$\{hydra:runtime\.output_dir\}' gives each job its own directory",
    ),
    # ... which then runs, and ends with the command that reports it (make report, below).
    Step(
        f"{PY} -m magaisil.train --multirun hydra/launcher=parallel algo=magaisil,magail demos=suboptimal "
        f"seed=0 {TINY} {SMALL_D} run_dir='${{hydra:runtime.output_dir}}'",
        0,
        r"\[[\d\-: ,]+\]\[HYDRA\] Joblib\.Parallel\(n_jobs=2",
    ),
    # Ten seeds in one job (two here): seed 0's default run dir holds the first job's run ...
    Step(
        f"{PY} -m magaisil.train 'seeds=[0,1]' {TINY} {SMALL_D}",
        1,
        r"magaisil\.train: error: run_dir=outputs/runs/task1/magaisil-suboptimal/seed0 already holds a run",
    ),
    # ... so the batch goes into a directory of its own (its runs: .../seed0, .../seed1).
    Step(
        f"{PY} -m magaisil.train 'seeds=[0,1]' {TINY} {SMALL_D} run_dir=outputs/runs/batch",
        0,
        LOG + r"FINISHED after \d+ episodes .* Run dir outputs/runs/batch/seed0,",
    ),
    Step(
        f"{PY} -m magaisil.train resume=outputs/runs/main",
        0,
        r"run outputs/runs/main is finished \(\d+ episodes, budget 4\): nothing changed; "
        r"resume=outputs/runs/main episodes=N",
    ),
    # The set-up section's way to continue: on a finished run, nothing trains and the three evaluations
    # are current (printed, not run again).
    Step(
        "make -s train TRAIN_ARGS=resume=outputs/runs/main",
        0,
        r"run outputs/runs/main is finished \(\d+ episodes, budget 4\): nothing changed",
        suite=True,
    ),
    # The transfer test right after make train: make train evaluated Task II already, so it is current.
    Step(
        f"{PY} -m magaisil.evaluate checkpoint=outputs/runs/main task=task2",
        0,
        r"task2: success \d+%, mean eval return leader_0 -?[\d.]+, follower_0 -?[\d.]+",
        suite=True,
    ),
    Step(
        f"{PY} -m magaisil.evaluate checkpoint=outputs/runs/batch task=task2",
        1,
        r"magaisil\.evaluate: error: checkpoint=outputs/runs/batch is a seed batch, with no checkpoint of "
        r"its own: evaluate each of its runs \(seed0, seed1\)",
    ),
    Step(
        f"{PY} -m magaisil.train resume=outputs/runs/main episodes=8 progress=false",
        0,
        LOG + r"FINISHED after \d+ episodes .* Run dir outputs/runs/main,",
    ),
    # After the extension the Task II evaluation is of the earlier checkpoint: refused, naming why ...
    Step(
        f"{PY} -m magaisil.evaluate checkpoint=outputs/runs/main task=task2",
        1,
        r"magaisil\.evaluate: error: outputs/runs/main/eval/task2/metrics\.json already exists, an "
        r"evaluation of another checkpoint \(after \d+ episodes\): overwrite=true replaces it",
    ),
    # ... and replaced on request.
    Step(
        f"{PY} -m magaisil.evaluate checkpoint=outputs/runs/main task=task2 overwrite=true",
        0,
        r"task2: success \d+%, mean eval return leader_0",
    ),
    Step(
        f"{PY} -m magaisil.demos task=task1 expert=suboptimal episodes=2 out=my.pt plots=0",
        0,
        r"task1 suboptimal: 2 completed episodes",
    ),
    Step("make -s demos OVERWRITE=true", 0, r"\S"),
    Step('make -s report SWEEP="--eval-episodes 1"', 0, r"report: outputs/reports/[\d\-_]+/report\.md"),
)


def copy_repo(dst: Path) -> Path:
    """The repository's files as a clone would have them (tracked and untracked, not the ignored ones)."""
    names = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=REPO,
        capture_output=True,
        check=True,
        text=True,
    ).stdout.split("\0")
    for name in filter(None, names):
        src = REPO / name
        if src.is_file():
            (dst / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / name)
    # `make` wants its .venv; this pass uses the running interpreter: a stand-in venv stamp, newer than
    # the Makefile and pyproject.toml, so `make` does not install anything.
    stamp = dst / ".newcomer-venv" / ".installed"
    stamp.parent.mkdir()
    stamp.touch()
    return dst


def environment(root: Path) -> dict[str, str]:
    env = {**os.environ, "PYTHONPATH": str(root), "PY": sys.executable}
    env.pop("HYDRA_FULL_ERROR", None)
    return env


def shell_line(step: Step) -> str:
    """The step's command as run: ``make`` gets the interpreter and the stand-in venv as its variables."""
    if step.cmd.startswith("make "):
        return f"make PY={sys.executable} VENV=.newcomer-venv {step.cmd.removeprefix('make ')}"
    return step.cmd


@dataclass
class Result:
    step: Step
    rc: int
    first: str
    seconds: float
    output: str

    @property
    def ok(self) -> bool:
        return self.rc == self.step.rc and re.match(self.step.first, self.first) is not None


def run_step(step: Step, root: Path, timeout: float = 600) -> Result:
    t0 = time.perf_counter()
    proc = subprocess.run(
        shell_line(step),
        shell=True,
        cwd=root,
        env=environment(root),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=timeout,
    )
    lines = proc.stdout.splitlines()
    return Result(step, proc.returncode, lines[0] if lines else "", time.perf_counter() - t0, proc.stdout)


def run_pass(root: Path, steps: tuple[Step, ...] = STEPS) -> list[Result]:
    """Every step, in order, in ``root`` (a copy of the repository); stops at the first that fails."""
    results = []
    for step in steps:
        results.append(run_step(step, root))
        if not results[-1].ok:
            break
    return results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--keep", action="store_true", help="keep the temporary copy (its path is printed)")
    parser.add_argument("--copy", type=Path, help="go on in a kept copy (with --start), instead of a new one")
    parser.add_argument("--start", type=int, default=1, help="the first step to run (1-based)")
    args = parser.parse_args()
    tmp = args.copy or Path(tempfile.mkdtemp(prefix="magaisil-newcomer-"))
    t0 = time.perf_counter()
    try:
        results = run_pass(tmp if args.copy else copy_repo(tmp), STEPS[args.start - 1 :])
        for r in results:
            print(
                f"{'ok  ' if r.ok else 'FAIL'} {r.seconds:6.1f} s  rc {r.rc}  {r.step.cmd}\n      {r.first}"
            )
        failed = [r for r in results if not r.ok]
        if failed:
            print(f"\n{failed[0].output[-3000:]}")
        took = time.perf_counter() - t0
        print(
            f"{len(results)} of {len(STEPS) - args.start + 1} steps run, {len(failed)} failed, {took:.0f} s"
        )
        if args.keep:
            print(f"copy: {tmp}")
        return 1 if failed or len(results) < len(STEPS) - args.start + 1 else 0
    finally:
        if not args.keep and not args.copy:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
