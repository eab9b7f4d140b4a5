"""gyrover's on-disk cache: where it lives, the hash of the sources that names it, and a
store for numeric results that are slow to compute (an LQR design from the symbolic model).

Everything lives under :func:`cache_dir` (``$GYROVER_CACHE_DIR``, default
``~/.cache/gyrover/jit``), then a directory named by :func:`package_hash`, the hash of
every ``.py`` file of the package: an edit to any source, and any file added, starts an
empty cache, so nothing computed by older code is read back. The compiled engines
(:mod:`gyrover.engine.cache`) and :func:`stored_arrays` share that directory.
"""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["cache_dir", "tree_hash", "package_hash", "stored_arrays"]

_ROOT = Path(__file__).resolve().parent  # the gyrover package


def cache_dir() -> Path:
    """Where gyrover caches compiled engines and computed designs."""
    base = os.environ.get("GYROVER_CACHE_DIR")
    return Path(base) if base else Path.home() / ".cache" / "gyrover" / "jit"


def tree_hash(root: Path) -> str:
    """SHA-256 of every ``.py`` file under ``root``: relative paths and contents."""
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        h.update(p.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(hashlib.sha256(p.read_bytes()).digest())
    return h.hexdigest()


@functools.cache
def package_hash() -> str:
    """:func:`tree_hash` of the gyrover package, once per process (the code that runs is
    the code imported, so the files read at the first call are the ones that count)."""
    return tree_hash(_ROOT)


@functools.cache
def _library_versions() -> str:
    # the libraries a stored result may come from (a sympy release may order a derived
    # expression otherwise, and so round otherwise); not the CPU: the designs are fixed
    # sequences of IEEE operations (gyrover.numerics), the same bits on every CPU
    from importlib.metadata import PackageNotFoundError, version

    parts = [platform.machine()]
    for lib in ("numpy", "scipy", "sympy", "control"):
        try:
            parts.append(f"{lib}={version(lib)}")
        except PackageNotFoundError:
            parts.append(f"{lib}=none")
    return ";".join(parts)


def stored_arrays(kind: str, key: str, compute: Callable[[], tuple[np.ndarray, ...]]
                  ) -> tuple[np.ndarray, ...]:
    """``compute()``, or the arrays it returned before for the same ``kind`` and ``key``.

    The arrays are kept exactly (``.npy`` in an ``.npz``) under ``cache_dir() /
    package_hash() / kind``, keyed by ``key``, the numeric libraries' versions and the
    CPU. A missing, unreadable or damaged entry is computed again and rewritten; a cache
    that cannot be written (read-only home) is skipped silently: it is only a cache.
    """
    digest = hashlib.sha256(f"{key}\0{_library_versions()}".encode()).hexdigest()[:32]
    folder = cache_dir() / package_hash()[:16] / kind
    path = folder / f"{digest}.npz"
    try:
        with np.load(path, allow_pickle=False) as z:
            n = int(z["n"])
            return tuple(np.array(z[f"a{i}"]) for i in range(n))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        pass
    out = tuple(np.asarray(a) for a in compute())
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(f, n=len(out), **{f"a{i}": a for i, a in enumerate(out)})
            os.replace(tmp, path)  # atomic: a reader sees the old entry or the new one
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    except OSError:
        pass
    return out
