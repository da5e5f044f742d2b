"""A headless Chromium on the review page, for the README's screenshot and the end-to-end test.

Needs selenium and Debian's ``chromium`` + ``chromium-driver``, which are not runtime dependencies:
selenium is imported only when a browser starts. ``MAGAISIL_CHROMIUM`` / ``MAGAISIL_CHROMEDRIVER`` point
at other binaries.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

CHROMIUM = os.environ.get("MAGAISIL_CHROMIUM", "/usr/bin/chromium")
CHROMEDRIVER = os.environ.get("MAGAISIL_CHROMEDRIVER", "/usr/bin/chromedriver")
# Without these Chromium reaches for the network at start-up and hangs on a machine that has none.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
)


def missing_binaries() -> list[str]:
    """The browser binaries that are not installed."""
    return [p for p in (CHROMIUM, CHROMEDRIVER) if shutil.which(p) is None]


@contextmanager
def headless_chromium(width: int = 1400, height: int = 1200, *extra_flags: str) -> Iterator[Any]:
    """A selenium Chrome driver on a throw-away profile, quit and its profile removed on exit."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    profile = tempfile.mkdtemp(prefix="magaisil-chromium-")
    flags = (*CHROMIUM_FLAGS, *extra_flags, f"--user-data-dir={profile}", f"--window-size={width},{height}")
    for flag in flags:
        options.add_argument(flag)
    try:
        driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    except BaseException:
        shutil.rmtree(profile, ignore_errors=True)
        raise
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)
