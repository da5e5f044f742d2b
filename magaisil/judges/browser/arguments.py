"""The review page's arguments, checked without binding a port or starting a server.

The training app asks this before it creates anything (a run dir, a file, an MLflow run), and the page's
constructor asks the same, so there is one copy of each check.
"""

from __future__ import annotations

import re
from typing import Any

from magaisil.judges.base import AWAY_S
from magaisil.judges.browser.server import is_loopback
from magaisil.judges.pace import Presence, check_on_full

TOKEN_PATTERN = re.compile(r"[A-Za-z0-9_-]{16,}")


def check_page_arguments(
    host: str = "127.0.0.1",
    port: int = 0,
    token: str | None = None,
    allow_remote: bool = False,
    max_pending: int = 16,
    on_full: str = "pace",
    away_s: float = AWAY_S,
    timeout_s: float | None = None,
    show_returns: bool = False,
    show_at_once: int = 4,
    **_: Any,
) -> None:
    """Every argument check of the constructor, without binding a port or starting a server: what the
    training app asks before it creates anything (one line naming the value; ``offers_dir`` and
    ``decision_log`` need none)."""
    if not isinstance(max_pending, int) or isinstance(max_pending, bool) or max_pending < 1:
        raise ValueError(f"BrowserJudge: max_pending must be a positive int, got {max_pending!r}")
    if not isinstance(show_at_once, int) or isinstance(show_at_once, bool) or not 1 <= show_at_once <= 9:
        raise ValueError(f"BrowserJudge: show_at_once must be an int in [1, 9], got {show_at_once!r}")
    check_on_full("BrowserJudge", on_full)
    Presence(away_s)  # its own check of away_s
    if timeout_s is not None and not timeout_s > 0:
        raise ValueError(f"BrowserJudge: timeout_s must be > 0 or None, got {timeout_s!r}")
    if not isinstance(show_returns, bool):
        raise ValueError(f"BrowserJudge: show_returns must be true or false, got {show_returns!r}")
    if not isinstance(port, int) or not 0 <= port <= 65535:
        raise ValueError(f"BrowserJudge: port must be an int in [0, 65535] (0 = any free), got {port!r}")
    if token is not None and not TOKEN_PATTERN.fullmatch(str(token)):
        raise ValueError("BrowserJudge: token must be >= 16 characters of A-Z a-z 0-9 _ -")
    if not is_loopback(host) and not allow_remote:
        raise ValueError(
            f"BrowserJudge: host {host!r} is not a loopback address; binding there exposes the page to "
            f"the network and needs allow_remote=true (an SSH tunnel to 127.0.0.1 is safer)"
        )
