"""The docs as a user meets them: the README is the front page (at most 200 lines, two figures at least) that
links every page of ``docs/``; every relative link and anchor resolves; every fenced ``python -m
magaisil.<app> ...`` line composes its config (without running the job); the judge example of
docs/extending.md runs as written; and docs/architecture.md's layout names every package module, read from
the package tree at test time, one line each (and no module that does not exist, but those of
``PENDING_MODULES``)."""

from __future__ import annotations

import re
import shlex
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf

from magaisil.config import register_configs

register_configs()  # the apps' schemas in Hydra's ConfigStore, as each app registers them on import
# Modules the layout lists that land with another branch; the merger empties this set once they are in, and
# from then on every listed module must exist.
PENDING_MODULES: set[str] = set()
REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
ARCHITECTURE = REPO / "docs" / "architecture.md"
PAGES = sorted((REPO / "docs").glob("*.md"))
DOCS = [README, *PAGES]
CONF_DIR = str(REPO / "conf")
FENCE = re.compile(r"^( *)```(\w*)[^\n]*\n(.*?)^\1```", re.M | re.S)
SHELL = ("bash", "sh", "shell")  # the fences whose lines are commands (every fence names its language)
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def rel(path: Path) -> str:
    return str(path.relative_to(REPO))


def fenced(text: str, langs: tuple[str, ...] | None = None) -> list[tuple[int, str]]:
    """Each fenced block's body (dedented) with the line number of its first line; only the blocks of
    ``langs`` when given."""
    blocks = []
    for m in FENCE.finditer(text):
        if langs is not None and m.group(2) not in langs:
            continue
        indent = len(m.group(1))
        body = "\n".join(line[indent:] for line in m.group(3).splitlines())
        blocks.append((text.count("\n", 0, m.start(3)) + 1, body))
    return blocks


def prose(text: str) -> str:
    """The text without its code (fenced blocks and inline code), where links are links."""
    return re.sub(r"`[^`\n]*`", "", FENCE.sub("", text))


def python_commands(path: Path) -> list[tuple[str, str, list[str]]]:
    """Every ``python -m magaisil...`` or ``python benchmarks/...`` command in a fenced block of ``path``:
    (where, the module or script, its arguments); continuation lines joined, ``&&`` chains split."""
    found = []
    for first, body in fenced(path.read_text(), SHELL):
        lines = body.replace("\\\n", " ").splitlines()
        for n, line in enumerate(lines):
            segments: list[list[str]] = [[]]
            for token in shlex.split(line, comments=True):
                segments.append([]) if token == "&&" else segments[-1].append(token)
            for words in segments:
                py = [i for i, w in enumerate(words) if w.endswith(("python", "python3"))]
                if not py:
                    continue
                rest = words[py[0] + 1 :]
                where = f"{rel(path)}:{first + n}"
                if rest[:1] == ["-m"] and rest[1].startswith("magaisil"):
                    found.append((where, rest[1], rest[2:]))
                elif rest and rest[0].startswith("benchmarks/"):
                    found.append((where, rest[0], rest[1:]))
    return found


COMMANDS = [c for path in DOCS for c in python_commands(path)]


def module_file(module: str) -> Path:
    base = REPO / Path(*module.split("."))
    for candidate in (base.with_suffix(".py"), base / "__main__.py"):
        if candidate.is_file():
            return candidate
    raise AssertionError(f"python -m {module}: no such module in the package")


def sources(entry: Path) -> str:
    """An entry point's source and that of the package modules it imports (where argparse lives)."""
    text = entry.read_text()
    for name in re.findall(r"from (magaisil[\w.]*) import", text):
        path = REPO / Path(*name.split("."))
        for candidate in (path.with_suffix(".py"), path / "__init__.py"):
            if candidate.is_file():
                text += candidate.read_text()
    return text


def overrides(args: list[str], tmp_path: Path) -> list[str]:
    """Hydra command-line arguments as compose takes them: the overrides (a sweep's first value) and the
    extra config dirs (``--config-dir DIR``: a temporary DIR with a copy of Task I under each task name the
    line asks for, as a user's own task file would be)."""
    parser = OverridesParser.create()
    out, dirs = [], []
    it = iter(args)
    for arg in it:
        if arg in ("--multirun", "-m", "..."):
            continue
        if arg in ("--config-dir", "-cd"):
            dirs.append(next(it))
            continue
        assert not arg.startswith("-"), f"{arg}: not an override compose can check"
        o = parser.parse_override(arg)
        value = next(o.sweep_string_iterator()) if o.is_sweep_override() else o.get_value_element_as_str()
        out.append(f"{o.get_key_element()}={value}")
    searchpath = []
    for name in dirs:
        conf = tmp_path / name
        for o in out:
            if o.startswith("task="):
                task = o.removeprefix("task=")
                (conf / "task").mkdir(parents=True, exist_ok=True)
                text = (REPO / "conf" / "task" / "task1.yaml").read_text()
                text = re.sub(r"(?m)^name: task1$", f"name: {task}", text)
                (conf / "task" / f"{task}.yaml").write_text(text)
        searchpath.append(f"file://{conf}")
    if searchpath:
        out.append(f"hydra.searchpath=[{','.join(searchpath)}]")
    return out


@pytest.fixture(scope="module")
def hydra_conf() -> Iterator[None]:
    """Hydra initialised once on ``conf/`` for every compose below (initialising is the slow part)."""
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        yield


@pytest.mark.usefixtures("hydra_conf")
@pytest.mark.parametrize(("where", "target", "args"), COMMANDS, ids=[c[0] for c in COMMANDS])
def test_every_fenced_command_composes(where: str, target: str, args: list[str], tmp_path: Path) -> None:
    """A Hydra app's line composes with that app's config; another entry point exists and has the flags."""
    if target.startswith("benchmarks/"):
        entry = REPO / target
        assert entry.is_file(), f"{where}: {target} does not exist"
    else:
        entry = module_file(target)
    text = sources(entry)
    config_name = re.search(r'config_name="(\w+)"', entry.read_text())  # the entry's own @hydra.main
    if config_name is None:  # argparse: each flag the line gives is one the entry point defines
        for flag in (a.split("=")[0] for a in args if a.startswith("--")):
            assert f'"{flag}"' in text, f"{where}: {target} has no option {flag}"
        return
    ovr = overrides(args, tmp_path)
    cfg = compose(config_name.group(1), overrides=ovr, return_hydra_config=True)
    groups = {p.name for p in (REPO / "conf").iterdir() if p.is_dir()}
    for key in (o.split("=")[0].lstrip("+") for o in ovr):
        if key.split("/")[0] in groups or "/" in key or key == "hydra.searchpath":
            continue  # a config group: its choice is its files' content, checked by composing
        assert OmegaConf.select(cfg, key, throw_on_resolution_failure=False) is not None, f"{where}: {key}"


@pytest.mark.parametrize("path", DOCS, ids=rel)
def test_every_fence_names_its_language(path: Path) -> None:
    """So that no block of commands escapes the check above as an unnamed one."""
    text = path.read_text()
    unnamed = [first for first, _ in fenced(text, ("",))]
    assert unnamed == [], f"{rel(path)}: fences without a language (bash, python, text) at lines {unnamed}"


def test_the_docs_have_fenced_commands() -> None:
    """The check above sees the commands (the everyday ones, the studies', a user's own task)."""
    targets = {t for _, t, _ in COMMANDS}
    assert {"magaisil.train", "magaisil.evaluate", "magaisil.demos", "magaisil.report"} <= targets
    assert any("--config-dir" in args for _, _, args in COMMANDS)
    assert len(COMMANDS) >= 20


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for line in FENCE.sub("", path.read_text()).splitlines():  # a heading's inline code counts
        m = re.match(r"#{1,6} (.*)", line)
        if m:
            s = slug(re.sub(r"[`*]", "", m.group(1)))
            n = seen.get(s, 0)
            seen[s] = n + 1
            out.add(s if n == 0 else f"{s}-{n}")
    return out


def links(path: Path) -> list[str]:
    return [t for t in LINK.findall(prose(path.read_text())) if not re.match(r"[a-z]+:", t)]


@pytest.mark.parametrize("path", DOCS, ids=rel)
def test_every_relative_link_resolves(path: Path) -> None:
    broken = []
    for target in links(path):
        file, _, anchor = target.partition("#")
        dest = (path.parent / file).resolve() if file else path
        if not dest.exists():
            broken.append(target)
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            broken.append(target)
    assert not broken, f"{rel(path)}: broken links {broken}"


def test_every_docs_page_is_linked_from_the_readme() -> None:
    linked = {(README.parent / t.partition("#")[0]).resolve() for t in links(README)}
    assert len(PAGES) >= 8  # world, judging, studies, ...
    assert [rel(p) for p in PAGES if p.resolve() not in linked] == []


def test_the_readme_is_a_front_page() -> None:
    lines = README.read_text().splitlines()
    assert len(lines) <= 200, f"README.md has {len(lines)} lines; move a section to docs/"
    setup = fenced(README.read_text())[0][1]  # the set-up: exactly the two commands
    assert [line.split("#")[0].strip() for line in setup.splitlines()] == ["make train", "make test"]
    figures = [t for t in links(README) if t.endswith(".png")]
    assert len(figures) >= 2, f"README.md shows {len(figures)} figures; the front page shows at least 2"


def layout() -> dict[str, str]:
    """docs/architecture.md's layout of ``magaisil/``: each listed path (``magaisil/envs/``,
    ``magaisil/envs/core.py``) with its line. One entry a line, indented two spaces a level under its
    folder."""
    section = ARCHITECTURE.read_text().split("\n## Layout\n", 1)[1].split("\n## ", 1)[0]
    block = fenced(section)[0][1].splitlines()
    start = next(n for n, line in enumerate(block) if line.split()[:1] == ["magaisil/"])
    entries = {"magaisil/": block[start]}
    folders = ["magaisil/"]  # the open folder at each depth
    for line in block[start + 1 :]:
        if not line.startswith(" "):
            break  # the next top-level folder
        depth = (len(line) - len(line.lstrip(" "))) // 2
        name = line.split()[0]
        assert 1 <= depth <= len(folders), f"the layout of architecture.md: {line!r} is not under a folder"
        assert name.endswith(("/", ".py")), (
            f"the layout of architecture.md: {line!r} names no module or folder"
        )
        del folders[depth:]
        path = folders[-1] + name
        assert path not in entries, f"the layout of architecture.md lists {path} twice"
        entries[path] = line
        if name.endswith("/"):
            folders.append(path)
    return entries


def modules() -> set[str]:
    """Every module of the package as the layout names it, and every folder that holds one (a package's
    ``__init__`` is its folder's line)."""
    package = REPO / "magaisil"
    out = set()
    for path in package.rglob("*.py"):
        if path.name != "__init__.py":
            out.add(path.relative_to(REPO).as_posix())
        out.update(f"{p.relative_to(REPO).as_posix()}/" for p in path.parents if p.is_relative_to(package))
    return out


def unlisted(listed: dict[str, str], present: set[str]) -> list[str]:
    return sorted(present - set(listed))


def stale(listed: dict[str, str], present: set[str], pending: set[str] = PENDING_MODULES) -> list[str]:
    """Listed paths that do not exist, unless ``pending`` (a module landing with another branch)."""
    return sorted(p for p in listed if p not in present and p not in pending)


def test_the_layout_names_every_package_module() -> None:
    listed, present = layout(), modules()
    assert len(present) >= 70 and "magaisil/training/loop.py" in present  # the walk sees the package
    assert unlisted(listed, present) == [], "the layout of architecture.md does not name these modules"
    assert stale(listed, present) == [], (
        "the layout of architecture.md names modules that do not exist (nor are pending)"
    )


def test_the_layout_check_sees_a_missing_module() -> None:
    """The check above fails when a module is added without its line, or a line outlives its module."""
    listed, present = layout(), modules()
    assert "magaisil/envs/currents.py" in unlisted(listed, present | {"magaisil/envs/currents.py"})
    del listed["magaisil/training/loop.py"]
    assert "magaisil/training/loop.py" in unlisted(listed, present)
    assert stale({"magaisil/gone.py": "  gone.py  removed"}, present) == ["magaisil/gone.py"]
    assert stale(listed, present, pending=set()) == sorted(PENDING_MODULES - present)


def section(path: Path, heading: str) -> str:
    """The text of one ``## heading`` section of a page."""
    return path.read_text().split(f"\n## {heading}\n", 1)[1].split("\n## ", 1)[0]


def trajectory_offer(offer_id: int, wall_distance: list[float], success: bool) -> Any:
    """An offer of a leader's T-step trajectory with the given wall distances (the rest zeros)."""
    import numpy as np

    from magaisil.data.episode import AgentTrajectory
    from magaisil.judges import Offer

    t = len(wall_distance)
    trajectory = AgentTrajectory(
        agent="leader_0",
        group="leader",
        observations=np.zeros((t, 6), np.float32),
        actions=np.zeros(t, np.int64),
        eval_rewards=np.ones(t, np.float32),
        positions=np.zeros((t + 1, 2), np.float32),
        headings=np.zeros(t + 1, np.float32),
        wall_distance=np.asarray(wall_distance, np.float32),
    )
    end = "success" if success else "wall"
    return Offer(offer_id, 0, "leader_0", "leader", trajectory, end, success, 0.0, [])


@pytest.mark.usefixtures("hydra_conf")
def test_the_judge_example_runs_as_written(tmp_path: Path) -> None:
    """docs/extending.md's judge: its class registers, its YAML composes and builds it through the path
    training takes (offer desk keys split off, make_judge), and it decides real offers by clearance. The
    judges import torch, so they are imported here: the other checks of this file stay light."""
    from magaisil.judges import JUDGES, make_judge, split_trainer_config

    text = section(REPO / "docs" / "extending.md", "A judge")
    (code,) = (body for _, body in fenced(text, ("python",)))
    (yaml,) = (body for _, body in fenced(text, ("yaml",)))
    (tmp_path / "trainer").mkdir()
    (tmp_path / "trainer" / "clearance.yaml").write_text(yaml)
    namespace: dict[str, object] = {}
    exec(compile(code, "docs/extending.md", "exec"), namespace)
    try:
        cfg = compose("train", overrides=["trainer=clearance", f"hydra.searchpath=[file://{tmp_path}]"])
        policy, kwargs = split_trainer_config(OmegaConf.to_container(cfg.trainer, resolve=True))
        assert policy.budget == 100
        judge = make_judge(**kwargs, decision_log=tmp_path / "decisions.jsonl")
        assert type(judge).__name__ == "ClearanceJudge" and judge.clearance == 5.0
        judge.offer(
            [
                trajectory_offer(0, [9.0, 5.5, 5.0], success=True),  # never nearer than 5 m: accepted
                trajectory_offer(1, [9.0, 4.9, 6.0], success=True),  # 4.9 m once: rejected
                trajectory_offer(2, [9.0, 8.0, 7.0], success=False),  # clear, but failed: rejected
            ]
        )
        decisions = judge.poll()
        assert [(d.offer_id, d.accepted, d.source) for d in decisions] == [
            (0, True, "clearance"),
            (1, False, "clearance"),
            (2, False, "clearance"),
        ]
        assert [d.accepted for d in judge.decision_log.read()] == [True, False, False]
    finally:
        JUDGES.pop("clearance", None)
