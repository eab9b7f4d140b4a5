"""Where compiled engines are cached, and the key that keeps the cache from going stale.

numba's own cache (``cache=True``) keys a function by its source file's time stamp and
its bytecode: it cannot see an edit to a kernel the function calls, and the engines are
closures over kernels from many modules. So every compiled entry point gets a cache
located by :func:`source_hash`, a hash of the text of *every* ``.py`` file under the
``gyrover`` package and of the module of every bound kernel that lives elsewhere: any
edit, and any file added, gives a new directory (``$GYROVER_CACHE_DIR``, default
``~/.cache/gyrover/jit``, then ``<hash>/``). Within it, numba's index distinguishes the
bound kernels (a closure's free variables are part of its index key).
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

from numba.core.caching import CompileResultCacheImpl, FunctionCache, _CacheLocator

from .._store import cache_dir, package_hash, tree_hash

__all__ = ["cache_dir", "source_hash", "tree_hash", "enable_cache"]

_ROOT = Path(__file__).resolve().parent.parent  # the gyrover package


@functools.cache
def _file_hash(path: str) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def source_hash(kernels: Iterable[Callable] = ()) -> str:
    """Hash of the gyrover sources and of the module file of every kernel in ``kernels``
    defined outside gyrover (a user's own law)."""
    h = hashlib.sha256(package_hash().encode())
    for fn in kernels:
        mod = sys.modules.get(getattr(fn, "__module__", "") or "")
        f = inspect.getsourcefile(mod) if mod is not None else None
        if f and not Path(f).resolve().is_relative_to(_ROOT):
            h.update(_file_hash(f).encode())
    return h.hexdigest()[:16]


def _cache_class(path: Path, tag: str) -> type[FunctionCache]:
    class Locator(_CacheLocator):
        def get_cache_path(self) -> str:
            return str(path)

        def get_source_stamp(self) -> str:
            return tag  # the directory already names the sources

        def get_disambiguator(self) -> str:
            return tag

        @classmethod
        def from_function(cls, py_func, py_file):
            return cls()

    class Impl(CompileResultCacheImpl):
        _locator_classes = [Locator]

    class Cache(FunctionCache):
        _impl_class = Impl

    return Cache


def enable_cache(dispatcher, key: str, tag: str) -> None:
    """Cache ``dispatcher`` (an ``njit`` function, not ``cache=True``) on disk under
    ``cache_dir() / key``; ``tag`` names it in that directory."""
    path = cache_dir() / key
    dispatcher._cache = _cache_class(path, tag)(dispatcher.py_func)
