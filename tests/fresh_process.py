"""Run a probe in a fresh interpreter, as a new user's process would start, for the tests
of what a process compiles, caches and emits (numba shows no assembly of cached code)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")


def run_fresh(code: str, cache_dir: Path, *, timeout: float = 900.0, **env: str) -> str:
    """The stdout of ``python -c code`` with gyrover from this checkout, its JIT cache in
    ``cache_dir`` (empty: everything compiles afresh) and ``env`` on top of the test's
    environment; a failing probe fails the test with the end of its stderr."""
    full = {**os.environ, "PYTHONPATH": SRC, "GYROVER_CACHE_DIR": str(cache_dir), **env}
    p = subprocess.run([sys.executable, "-c", code], env=full, capture_output=True,
                       text=True, timeout=timeout)
    assert p.returncode == 0, p.stderr[-2000:]
    return p.stdout
