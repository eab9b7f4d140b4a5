"""Public facade of the compiled engine (:mod:`gyrover.engine.compiled` and
:mod:`gyrover.engine.lanes`), kept for callers of ``gyrover.batch``."""

from __future__ import annotations

from .engine.cache import cache_dir
from .engine.compiled import compile_engine, rollout_compiled
from .engine.lanes import LANES, lanes_cover
from .engine.spec import BatchResult, BatchSpec

__all__ = ["rollout_numba", "compile_engine", "cache_dir", "LANES", "lanes_cover"]


def rollout_numba(b: BatchSpec, lanes: bool | None = None) -> BatchResult:
    """:func:`gyrover.engine.compiled.rollout_compiled` (``lanes``: force the lane driver
    on or off; default: when the controller and the robot declare it)."""
    return rollout_compiled(b, lanes)
