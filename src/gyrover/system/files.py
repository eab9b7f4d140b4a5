"""Small files the on-board programs share through the run directory, written atomically."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["write_atomic"]


def write_atomic(path: str | Path, text: str, *, private: bool = False) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename, so that a reader
    (another program, a restarted one) sees the old content or the new, never a part.
    ``private``: readable by the owner only (mode 600: the token, the session ids).
    Raises OSError."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if private else 0o666)
    if private:
        os.fchmod(fd, 0o600)  # a temporary file left by a killed writer keeps its mode
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)
