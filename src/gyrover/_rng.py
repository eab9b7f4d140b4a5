"""Counter-based random numbers, identical in the numpy and the numba engines.

Every random draw is a pure function of ``(seed, counter, channel)``: the run's seed,
the sample index and a channel number (which sensor, which axis). Nothing depends on
the order in which runs are executed, on threads, on chunking across workers, or on the
engine, so the same seed gives the same run bit for bit everywhere.

The mixer is SplitMix64 (Steele, Lea & Flood 2014), applied twice; normals use the
Box-Muller transform of two such uniforms.
"""

from __future__ import annotations

import numpy as np

from ._jit import kernel
from .elementary import cos_k, log_k

__all__ = ["uniform_k", "normal_k", "seed_for"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_CH = np.uint64(0xD1B54A32D192ED03)
_INV53 = 1.0 / 9007199254740992.0  # 2**-53


@kernel
def _mix(z):
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@kernel
def uniform_k(seed, counter, channel):
    """Uniform draw in (0, 1) from uint64 ``seed``, integer ``counter`` and ``channel``."""
    z = _mix(seed + _GOLDEN * (np.uint64(counter) + np.uint64(1)))
    z = _mix(z ^ (_CH * (np.uint64(channel) + np.uint64(1))))
    return (np.float64(z >> _S11) + 0.5) * _INV53


@kernel
def normal_k(seed, counter, channel):
    """Standard normal draw (Box-Muller on channels 2*channel and 2*channel + 1)."""
    u1 = uniform_k(seed, counter, 2 * channel)
    u2 = uniform_k(seed, counter, 2 * channel + 1)
    return np.sqrt(-2.0 * log_k(u1)) * cos_k(2.0 * np.pi * u2)


def seed_for(base_seed: int, run_index: np.ndarray | int) -> np.ndarray:
    """Per-run uint64 seeds derived from a base seed and run indices (chunking-independent)."""
    idx = np.asarray(run_index, dtype=np.uint64)
    with np.errstate(over="ignore"):
        return _mix(np.uint64(base_seed) * _GOLDEN + _mix(idx + np.uint64(1)))
