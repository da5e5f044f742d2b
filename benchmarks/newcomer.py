"""A newcomer's pass through the README: ``make train``, then every command of its "Everyday commands" block,
in order, each with a tiny budget, in a temporary copy of the repository (the tracked files and the working
tree's untracked ones), so nothing lands in this checkout's outputs/.

    python benchmarks/newcomer.py            # the whole pass (~10-20 min on a busy 2-core machine)
    python benchmarks/newcomer.py --keep     # and keep the copy, to look at what each command wrote
    python benchmarks/newcomer.py --copy DIR --start 5   # go on in a kept copy from step 5

The commands are the README's own: :func:`readme_commands` reads the block, and the pass refuses to start
when a README command has no step (or the steps' order is not the README's), so it cannot drift from the
page. Each step is a README command with what makes it tiny appended (``episodes=4 ...``: the last value of a
key wins); a few steps between them check what the README says around its commands (``add episodes=2000 to
extend``, a stale evaluation refused, then replaced). Every step must end with its exit code (0 for each
README command) and print what it should. Not run: ``make benchmark`` (minutes whatever the budget). It
prints one line per step (ok or FAIL, seconds, exit code, command) and the failures' output, goes on after
a failure (a later step may fail only because of it), and exits 1 when a step failed; tests/test_newcomer.py
runs the steps marked ``suite``.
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
PY = "$PY"  # the README's .venv/bin/python: here the interpreter running this pass
NOT_RUN = {"make benchmark": "minutes whatever the budget"}  # README commands this pass leaves out


def readme_commands(readme: Path = REPO / "README.md") -> list[str]:
    """The commands of README.md's "Everyday commands" block, in order: a continued line joined, comments
    dropped, ``a; b`` as two commands, runs of blanks as one."""
    block = re.search(r"^## Everyday commands\n+```bash\n(.*?)^```", readme.read_text(), re.M | re.S)
    if block is None:
        raise ValueError(f"{readme}: no ```bash block under '## Everyday commands'")
    commands = []
    for line in block[1].replace("\\\n", " ").splitlines():
        code = re.sub(r"\s+#\s.*$", "", line)
        commands += [" ".join(part.split()) for part in code.split(";") if part.strip()]
    return commands


@dataclass(frozen=True)
class Step:
    """One command: ``line`` (a README command as :func:`readme_commands` gives it, or one the README's
    text implies), ``extra`` appended to make it tiny (for ``make``: its variables), the exit code it must
    end with and a regex its output (stdout and stderr together, as a terminal shows them) must contain."""

    line: str
    extra: str = ""
    rc: int = 0
    expect: str = ""
    everyday: bool = True  # one of the README's everyday commands (else: set-up, or a check between them)
    suite: bool = False  # also run by tests/test_newcomer.py (the representative subset)

    @property
    def cmd(self) -> str:
        base = self.line.replace(".venv/bin/python", PY)
        if base.startswith("make "):
            base = "make -s " + base.removeprefix("make ")
        return f"{base} {self.extra}".strip()


TRAIN = ".venv/bin/python -m magaisil.train"
EVALUATE_TASK2 = ".venv/bin/python -m magaisil.evaluate checkpoint=outputs/runs/main task=task2"
STEPS = (
    Step(
        "make train",
        f'TRAIN_ARGS="{TINY} {SMALL_D}"',
        expect=LOG + r"FINISHED after \d+ episodes(.|\n)*^task3: .*success \d+%",
        everyday=False,
        suite=True,
    ),
    Step(
        f"{TRAIN} task=task1 algo=magaisil demos=suboptimal seed=0",
        f"{TINY} {SMALL_D}",
        expect=LOG + r"FINISHED after \d+ episodes .* Run dir outputs/runs/task1/magaisil-suboptimal/seed0,",
    ),
    Step(
        f"{TRAIN} +variant=bc_assist",
        f"{TINY} {SMALL_D} algo.bc_warmstart_steps=20 algo.bc_on_swap_steps=0",
        expect=LOG + r"FINISHED .* Run dir outputs/runs/task1/magaisil_bc_assist-suboptimal/seed0,",
    ),
    Step(  # 12 jobs, each in its own sweep subdirectory (make report, below, reports this sweep)
        f"{TRAIN} --multirun hydra/launcher=parallel algo=magaisil,magail demos=optimal,suboptimal "
        "seed=0,1,2 \"run_dir='\\${hydra:runtime.output_dir}'\"",
        f"{TINY} {SMALL_D}",
        expect=r"\[HYDRA\] Joblib\.Parallel\(n_jobs=2",
    ),
    # Ten seeds in one job, after the one-job line: the batch has a run dir of its own by default, apart
    # from the solo run of its first seed (.../seed0, above).
    Step(
        f"{TRAIN} 'seeds=[0,1,2,3,4,5,6,7,8,9]'",
        f"{TINY} {SMALL_D}",
        expect=LOG + r"FINISHED .* Run dir outputs/runs/task1/magaisil-suboptimal/seeds0-9/seed9,",
    ),
    Step(
        f"{TRAIN} resume=outputs/runs/main",
        expect=r"run outputs/runs/main is finished \(\d+ episodes, budget 4\): nothing changed; "
        r"resume=outputs/runs/main episodes=N",
    ),
    # The set-up section's way to continue: on a finished run, nothing trains and the three evaluations
    # are current (printed, not run again).
    Step(
        "make train",
        "TRAIN_ARGS=resume=outputs/runs/main",
        expect=r"run outputs/runs/main is finished \(\d+ episodes, budget 4\): nothing changed",
        everyday=False,
        suite=True,
    ),
    # The transfer test right after make train: make train evaluated Task II already, so it is current.
    Step(
        EVALUATE_TASK2,
        expect=r"^task2: .*success \d+%, mean eval return leader_0 -?[\d.]+, follower_0 -?[\d.]+",
        suite=True,
    ),
    # "add episodes=2000 to extend": the finished run goes on to 8 episodes ...
    Step(
        f"{TRAIN} resume=outputs/runs/main",
        "episodes=8 progress=false",
        expect=LOG + r"FINISHED after \d+ episodes .* Run dir outputs/runs/main,",
        everyday=False,
    ),
    # ... after which the Task II evaluation is of the earlier checkpoint: refused, naming why ...
    Step(
        EVALUATE_TASK2,
        rc=1,
        expect=r"^magaisil\.evaluate: error: outputs/runs/main/eval/task2/metrics\.json already exists, an "
        r"evaluation of another checkpoint \(after \d+ episodes\): overwrite=true replaces it",
        everyday=False,
    ),
    # ... and replaced on request.
    Step(EVALUATE_TASK2, "overwrite=true", expect=r"^task2: .*success \d+%", everyday=False),
    Step(
        ".venv/bin/python -m magaisil.demos task=task1 expert=suboptimal episodes=20 out=my.pt",
        "episodes=2 num_envs=2 plots=0",
        expect=r"^task1 suboptimal: 2 completed episodes .*\n  store: my\.pt$",
        suite=True,
    ),
    Step("make demos OVERWRITE=true", expect=r"^task3 suboptimal: 20 completed episodes"),
    Step("make report", 'SWEEP="--eval-episodes 1"', expect=r"^report: outputs/reports/[\d\-_]+/report\.md"),
)


def uncovered(commands: list[str], steps: tuple[Step, ...] = STEPS) -> list[str]:
    """What keeps the steps from being the README's everyday commands in order: a command without a step,
    or a step whose line the README does not have (empty when they match)."""
    wanted = [c for c in commands if c not in NOT_RUN]
    have = [s.line for s in steps if s.everyday]
    missing = [f"README: {c}" for c in wanted if c not in have] + [
        f"step: {c}" for c in have if c not in wanted
    ]
    if missing or have == wanted:
        return missing
    return [f"order: the README has {wanted}, the steps {have}"]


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
        return self.rc == self.step.rc and re.search(self.step.expect, self.output, re.M) is not None


def run_step(step: Step, root: Path, timeout: float = 1800) -> Result:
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


def run_pass(root: Path, steps: tuple[Step, ...] = STEPS, stop_first: bool = False) -> list[Result]:
    """Every step, in order, in ``root`` (a copy of the repository); with ``stop_first``, up to the first
    that fails."""
    results = []
    for step in steps:
        results.append(run_step(step, root))
        print(line_of(len(results), results[-1]), flush=True)
        if stop_first and not results[-1].ok:
            break
    return results


def line_of(index: int, r: Result) -> str:
    return f"{index:2d} {'ok  ' if r.ok else 'FAIL'} {r.seconds:6.1f} s  rc {r.rc}  {r.step.cmd}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--keep", action="store_true", help="keep the temporary copy (its path is printed)")
    parser.add_argument("--copy", type=Path, help="go on in a kept copy (with --start), instead of a new one")
    parser.add_argument("--start", type=int, default=1, help="the first step to run (1-based)")
    parser.add_argument("--stop-first", action="store_true", help="stop at the first step that fails")
    args = parser.parse_args()
    gaps = uncovered(readme_commands())
    if gaps:
        print("the steps are not the README's everyday commands:\n  " + "\n  ".join(gaps), file=sys.stderr)
        return 1
    tmp = args.copy or Path(tempfile.mkdtemp(prefix="magaisil-newcomer-"))
    t0 = time.perf_counter()
    try:
        steps = STEPS[args.start - 1 :]
        results = run_pass(tmp if args.copy else copy_repo(tmp), steps, args.stop_first)
        failed = [(i, r) for i, r in enumerate(results, args.start) if not r.ok]
        for i, r in failed:
            print(f"\n{line_of(i, r)}\n{r.output[-3000:]}")
        took = time.perf_counter() - t0
        print(f"{len(results)} of {len(steps)} steps run, {len(failed)} failed, {took:.0f} s")
        if args.keep:
            print(f"copy: {tmp}")
        return 1 if failed or len(results) < len(steps) else 0
    finally:
        if not args.keep and not args.copy:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
