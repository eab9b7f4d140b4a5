"""Timing statistics of the live programs: period error, latency, overruns, machine stalls."""

from __future__ import annotations

import array
import math
import os
import time

import numpy as np

__all__ = ["Samples", "sleep_until", "SPIN_NS", "HIST_EDGES_MS"]

#: bin edges of the timing histograms in run summaries [ms]
HIST_EDGES_MS = [0.0, 0.05, 0.1, 0.2, 0.5, 1.0, 1.5, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0]

#: the hybrid sleep spins (yielding) for the last SPIN_NS before a deadline
SPIN_NS = 300_000


class Samples:
    """A growing record of one timing quantity [s], summarised as p50/p99/p99.9/max."""

    def __init__(self, cap: int = 2_000_000) -> None:
        self._a = array.array("d")
        self.cap = cap
        self.dropped = 0

    def add(self, x: float) -> None:
        if len(self._a) < self.cap:
            self._a.append(x)
        else:
            self.dropped += 1

    def __len__(self) -> int:
        return len(self._a)

    def values(self) -> np.ndarray:
        return np.frombuffer(self._a, dtype=float) if len(self._a) else np.zeros(0)

    def summary(self) -> dict:
        """p50, p99, p99.9, max and the count, in milliseconds (None when empty)."""
        v = self.values()
        if v.size == 0:
            return {"n": 0, "p50_ms": None, "p99_ms": None, "p999_ms": None, "max_ms": None}
        p = np.percentile(v, [50, 99, 99.9]) * 1e3
        out = {"n": int(v.size), "p50_ms": float(p[0]), "p99_ms": float(p[1]),
               "p999_ms": float(p[2]), "max_ms": float(v.max() * 1e3)}
        return {k: (x if not isinstance(x, float) or math.isfinite(x) else None)
                for k, x in out.items()}

    def histogram(self, edges_ms: list[float]) -> dict:
        """Counts in the bins ``edges_ms`` (plus one for values beyond the last edge)."""
        v = self.values() * 1e3
        c, _ = np.histogram(v, bins=[*edges_ms, np.inf])
        return {"edges_ms": list(edges_ms), "counts": [int(x) for x in c]}


def sleep_until(deadline_ns: int, stop=None) -> int:
    """Hybrid sleep to a CLOCK_MONOTONIC deadline: sleep until SPIN_NS before it, then spin
    with ``os.sched_yield()`` (a plain spin would starve the bus's callback threads).
    Returns the wake-up time [ns]."""
    while True:
        now = time.monotonic_ns()
        rem = deadline_ns - now
        if rem <= 0:
            return now
        if rem > SPIN_NS:
            time.sleep((rem - SPIN_NS) * 1e-9)
        else:
            os.sched_yield()
