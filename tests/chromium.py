"""Debian's Chromium for the browser tests, found the way scripts/system-deps installs it.

A missing browser fails the test, never skips it: a suite that skips the console's
browser tests would pass with the console broken.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

__all__ = ["chromium_path", "ARGS"]

#: the flags a headless Chromium needs in a container (root: no sandbox)
ARGS = ["--no-sandbox", "--headless", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]


def chromium_path() -> str:
    """Chromium's executable on PATH (``chromium``, ``chromium-browser``) or in /usr/bin."""
    for name in ("chromium", "chromium-browser"):
        exe = shutil.which(name)
        if exe:
            return exe
    if Path("/usr/bin/chromium").exists():
        return "/usr/bin/chromium"
    pytest.fail("Chromium is missing: `make test` and `.ci/run` install it with "
                "scripts/system-deps (apt-get install -y chromium)")
