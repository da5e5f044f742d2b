"""What the apps share on the console: third-party INFO chatter lowered, and config errors in one line.

torchrl and MLflow configure their own loggers when imported (torchrl's ``Initialized LazyTensorStorage``
lines, MLflow's and alembic's "Creating initial MLflow database tables" ones), after Hydra set up logging,
so their levels are set once they are imported, at the start of each job. Errors: Hydra prints a
traceback for any exception; by default an app prints one line naming the problem instead (the full
traceback with ``HYDRA_FULL_ERROR=1``, Hydra's own switch).
"""

from __future__ import annotations

import functools
import importlib
import logging
import os
import re
import sys
import traceback
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, NoReturn

# library -> the loggers it configures on import
LIBRARY_LOGGERS = {"torchrl": ("torchrl",), "mlflow": ("mlflow", "alembic")}
FULL_ERROR = "HYDRA_FULL_ERROR"
# Lines of Hydra's and OmegaConf's messages that add nothing for a person (search path, object types).
_NOISE = ("full_key:", "object_type=", "reference_type=", "Config search path", "provider=")
# The schemas registered in a config group (``algo/<name>_schema``) are what conf/algo/*.yaml start from,
# not choices: Hydra's list of a group's options leaves them out here.
_SCHEMA_OPTION = re.compile(r"\w+_schema")


def quiet_libraries(verbose: bool = False, libraries: Iterable[str] = ("torchrl",)) -> None:
    """Import ``libraries`` (so their own logging set-up has run) and lower their loggers to WARNING;
    ``verbose`` leaves them at INFO."""
    level = logging.INFO if verbose else logging.WARNING
    for lib in libraries:
        importlib.import_module(lib)
        for name in LIBRARY_LOGGERS[lib]:
            logging.getLogger(name).setLevel(level)


def one_line(err: BaseException) -> str:
    """An exception's message on one line: its meaningful lines joined, Hydra's search path left out."""
    lines = []
    for line in str(err).splitlines():
        line = line.strip()
        if line.startswith("Config search path"):
            break
        if line and not line.startswith(_NOISE) and not _SCHEMA_OPTION.fullmatch(line):
            lines.append(line)
    text = " ".join(lines) or type(err).__name__
    cause = err.__cause__
    if cause is not None and str(cause).splitlines() and str(cause).splitlines()[0] not in text:
        text += ": " + one_line(cause)  # Hydra's override errors keep the reason in their cause
    return text


def closed_schema_error(err: BaseException) -> BaseException:
    """Hydra's answer to an override of a key a typed schema lacks ("Could not override 'algo.ppo.lrr'. To
    append to your config use +algo.ppo.lrr=1") as the schema's own error: the schemas are closed, so
    appending would only let the typo in (:func:`magaisil.checks.check_closed` refuses it too)."""
    from magaisil.checks import schema_key_error

    if not str(err).startswith("Could not override") or err.__cause__ is None:
        return err
    return schema_key_error(err.__cause__) or err


def task_file_advice(path: Path) -> str:
    """How Hydra finds the task file at ``path``: as ``DIR/task/NAME.yaml`` (only ``.yaml`` files)."""
    rename = "" if path.suffix == ".yaml" else f" as {path.stem}.yaml"
    if not path.is_file():
        return f"there is no file {path}"
    if path.parent.name == "task":
        return f"here: --config-dir {path.parent.parent} task={path.stem}" + (
            rename and f", once renamed{rename[3:]}"
        )
    move = f"put it in {path.parent / 'task'}/{rename}"
    return f"here: {move} and pass --config-dir {path.parent} task={path.stem}"


def task_path_hint(argv: list[str]) -> str | None:
    """``task=/path/my_task.yaml`` names a file, which Hydra looks up as a config name: say what works."""
    for arg in argv:
        if arg.startswith(("task=", "+task=")):
            value = arg.split("=", 1)[1]
            if "/" in value or value.endswith((".yaml", ".yml")):
                advice = task_file_advice(Path(value).expanduser().absolute())
                how = "a task file is given as --config-dir DIR task=NAME, for DIR/task/NAME.yaml"
                return f"{arg}: {how} ({advice})"
    return None


def device_hint(argv: list[str]) -> str | None:
    """``device=cuda`` (or ``cuda:N``) that this torch or this machine cannot give: one line before Hydra
    creates anything (the apps' own check, in :func:`job`, covers a device set in a config file)."""
    from magaisil.checks import DEVICE_PATTERN, check_device

    for arg in argv:
        key, sep, value = arg.lstrip("+").partition("=")
        if key != "device" or not sep:
            continue
        for one in value.split(","):  # a sweep's values
            if one.strip().startswith("cuda") and DEVICE_PATTERN.fullmatch(one.strip()):
                try:
                    check_device(one.strip())
                except ValueError as err:
                    return str(err)
    return None


class AppError(SystemExit):
    """A failure reported as one line. A SystemExit, so that Hydra neither wraps it in its own report
    ("Error executing job ...") nor, raised from a callback, turns it into a warning."""

    def __init__(self, err: BaseException) -> None:
        text = one_line(closed_schema_error(err))
        super().__init__(f"{_APP}: error: {text}  ({FULL_ERROR}=1 for the full traceback)")
        self.error = err


_APP = "magaisil"
_ONE_LINE = False  # set by run_app (the command line) unless HYDRA_FULL_ERROR=1; the Python API raises


def fail(err: Exception) -> NoReturn:
    """Raise ``err`` as one line on the command line of a single run; as itself otherwise (a sweep's
    jobs, the Python API, ``HYDRA_FULL_ERROR=1``)."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    multirun = HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN
    if _ONE_LINE and not multirun:
        raise AppError(err) from err
    raise err


def refuse(err: Exception) -> NoReturn:
    """A refusal from a Hydra callback (which Hydra would turn into a warning): one line on the command
    line, the traceback with ``HYDRA_FULL_ERROR=1``; either way nothing is written."""
    if _ONE_LINE:
        raise AppError(err) from err
    traceback.print_exception(err)
    raise SystemExit(1)


def job(fn: Callable[[Any], Any]) -> Callable[[Any], Any]:
    """Decorator of an app's task function (under ``@hydra.main``): the config is checked against its
    schema first (:func:`magaisil.config.validate_app`: a ``+key`` the schema lacks, values, the device),
    and errors go through :func:`fail`."""
    from magaisil.config import validate_app

    @functools.wraps(fn)
    def wrapper(cfg: Any) -> Any:
        try:
            validate_app(cfg)
            return fn(cfg)
        except Exception as err:
            fail(err)

    return wrapper


def run_app(main: Callable[[], object], app: str) -> None:
    """Run a ``@hydra.main`` function; a failure prints ``<app>: error: <one line>`` and exits with 1."""
    global _APP, _ONE_LINE
    _APP = app
    if os.environ.get(FULL_ERROR) == "1":
        main()
        return
    hint = task_path_hint(sys.argv[1:]) or device_hint(sys.argv[1:])
    if hint:
        sys.exit(f"{app}: error: {hint}")
    _ONE_LINE = True
    os.environ[FULL_ERROR] = "1"  # Hydra then re-raises its own errors (composition) instead of printing
    try:
        main()
    except KeyboardInterrupt:  # the second Ctrl-C (the first stops at a checkpoint): no traceback
        sys.exit(f"{app}: aborted; the run's last checkpoint is kept")
    except Exception as err:
        raise AppError(err) from None
    finally:
        os.environ.pop(FULL_ERROR, None)
