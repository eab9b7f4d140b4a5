"""Counter-based random numbers, identical in the numpy and the numba engines.

Every random draw is a pure function of ``(seed, counter, channel)``: the run's seed,
the sample index and a channel number (which sensor, which axis). Nothing depends on
the order in which runs are executed, on threads, on chunking across workers, or on the
engine, so the same seed gives the same run bit for bit everywhere.

Two generators:

* :func:`philox4x32_k`, Philox-4x32-10 (Salmon, Moraes, Dror & Shaw, "Parallel random
  numbers: as easy as 1, 2, 3", SC 2011): 32-bit words, whose 32 x 32 -> 64-bit
  products are one SIMD instruction on every x86-64 (``pmuludq``), so a compiled loop
  over runs can vectorise it. The hardware noise (:func:`normal_k`, Box-Muller with
  gyrover's own :func:`~gyrover.elementary.log_k` and
  :func:`~gyrover.elementary.sincos_k`) draws from it inside the engines.
* SplitMix64 (Steele, Lea & Flood 2014) applied twice, :func:`uniform_k`: used outside
  the engines, for the per-run seeds (:func:`seed_for`) and the random starts of
  :mod:`gyrover.studies`.
"""

from __future__ import annotations

import numpy as np

from ._jit import kernel
from .elementary import log_k, sincos_k

__all__ = ["uniform_k", "normal_k", "philox4x32_k", "seed_for"]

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


# Philox-4x32: multipliers and Weyl key increments of Random123 (philox.h)
_PM0 = np.uint64(0xD2511F53)
_PM1 = np.uint64(0xCD9E8D57)
_PW0 = np.uint64(0x9E3779B9)
_PW1 = np.uint64(0xBB67AE85)
_LO32 = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)
_S5 = np.uint64(5)
_S6 = np.uint64(6)
_TWO_PI = 6.283185307179586


@kernel
def _philox_round(c0, c1, c2, c3, k0, k1):
    p0 = _PM0 * c0  # 32 x 32 -> 64 bits: exact in uint64
    p1 = _PM1 * c2
    return (p1 >> _S32) ^ c1 ^ k0, p1 & _LO32, (p0 >> _S32) ^ c3 ^ k1, p0 & _LO32


@kernel
def philox4x32_k(c0, c1, c2, c3, k0, k1):
    """Philox-4x32-10 of the counter (c0, c1, c2, c3) under the key (k0, k1).

    Every argument and result is a uint64 holding a 32-bit word. Known-answer vectors of
    Random123 in tests/test_rng.py.
    """
    for _ in range(9):
        c0, c1, c2, c3 = _philox_round(c0, c1, c2, c3, k0, k1)
        k0 = (k0 + _PW0) & _LO32
        k1 = (k1 + _PW1) & _LO32
    return _philox_round(c0, c1, c2, c3, k0, k1)


@kernel
def _u53(a, b):
    # uniform in (0, 1) from 27 + 26 bits of two words, exact in double
    return (np.float64(a >> _S5) * 67108864.0 + np.float64(b >> _S6) + 0.5) * _INV53


@kernel
def normal_k(seed, counter, channel):
    """Standard normal draw for (uint64 ``seed``, sample ``counter``, ``channel``).

    One Philox-4x32-10 block (key: the two halves of the seed; counter: the two halves
    of ``counter``, ``channel``, 0) gives two 53-bit uniforms u1, u2 in (0, 1); the
    draw is the Box-Muller sqrt(-2 log u1) cos(2 pi u2), with gyrover's own ``log`` and
    ``cos`` (:mod:`gyrover.elementary`), so numpy and numba give the same bits. Tails
    reach sqrt(-2 log 2^-54) = 8.65 standard deviations.
    """
    s = np.uint64(seed)
    n = np.uint64(counter)
    w0, w1, w2, w3 = philox4x32_k(
        n & _LO32, n >> _S32, np.uint64(channel), np.uint64(0), s & _LO32, s >> _S32
    )
    u1 = _u53(w0, w1)
    u2 = _u53(w2, w3)
    return np.sqrt(-2.0 * log_k(u1)) * sincos_k(_TWO_PI * u2)[1]


def seed_for(base_seed: int, run_index: np.ndarray | int) -> np.ndarray:
    """Per-run uint64 seeds derived from a base seed and run indices (chunking-independent)."""
    idx = np.asarray(run_index, dtype=np.uint64)
    with np.errstate(over="ignore"):
        return _mix(np.uint64(base_seed) * _GOLDEN + _mix(idx + np.uint64(1)))
