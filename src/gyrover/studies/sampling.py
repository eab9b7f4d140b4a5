"""The one start sampler of every study: counter-based uniform draws.

Run ``i`` of a study with base seed ``S`` draws its numbers from the counter-based
generator of :mod:`gyrover._rng`, keyed by ``(seed_for(S, i), channel)``: a run's draws
depend only on the base seed, its index and the channel, never on how many runs are
made, how they are chunked or where they run. Sweeps, ROA maps, Monte Carlo and
robustness studies and the report all draw through :func:`uniforms`; the generators of the
docs' numbers (``docs/gen``) through :func:`uniform_box`, its named-range form.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .._rng import seed_for, uniform_k

__all__ = ["uniforms", "uniform_box", "draw_starts", "START_COUNTER"]

#: Counter slot of start draws (the engine's noise uses counters below 2^32).
START_COUNTER = 2**32


def uniforms(seed: int, n: int, channels: int, first: int = 0) -> np.ndarray:
    """(n, channels) uniform draws in (0, 1): run i, channel ``first + c``."""
    seeds = seed_for(seed, np.arange(n))
    out = np.empty((n, channels))
    with np.errstate(over="ignore"):
        for c in range(channels):
            out[:, c] = uniform_k(seeds, START_COUNTER, first + c)
    return out


def uniform_box(seed: int, n: int, ranges: Mapping[str, tuple[float, float]],
                first: int = 0) -> dict[str, np.ndarray]:
    """``n`` draws of each named quantity, uniform in its ``(lo, hi)`` range.

    The c-th key of ``ranges`` is ``lo + (hi - lo) * u`` with ``u`` channel ``first + c``
    of :func:`uniforms` (a range with ``lo == hi`` gives that value exactly). For draws
    that are not the studies' starts (a docs table's start family, a model mismatch)
    whose quantities are not state keys.
    """
    u = uniforms(seed, n, len(ranges), first)
    return {key: lo + (hi - lo) * u[:, c] for c, (key, (lo, hi)) in enumerate(ranges.items())}


def draw_starts(s0: np.ndarray, state_keys: tuple[str, ...],
                vary: Mapping[str, tuple[float, float]], n: int, seed: int) -> np.ndarray:
    """``n`` copies of the start ``s0`` with the keys of ``vary`` drawn uniformly in their
    ``(lo, hi)`` ranges (channel c for the c-th key)."""
    out = np.repeat(np.asarray(s0, dtype=float)[None], n, 0)
    u = uniforms(seed, n, len(vary))
    for c, (key, (lo, hi)) in enumerate(vary.items()):
        out[:, state_keys.index(key)] = lo + (hi - lo) * u[:, c]
    return out
