"""Grids and ranges of the study commands: ``LO:HI:N``, ``A,B,C``, ``LO:HI``, ``NAME=SPEC``.

Every parser raises ``ValueError`` with a one-line message for malformed or non-finite
input (the CLI turns it into exit status 2).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["parse_grid", "parse_interval", "parse_assignment"]


def _float(s: str, what: str) -> float:
    try:
        x = float(s)
    except ValueError:
        raise ValueError(f"{what}: expected a number, got {s!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{what}: value must be finite, got {s!r}")
    return x


def parse_grid(spec: str, what: str = "grid") -> np.ndarray:
    """Grid values from ``"lo:hi:n"`` (n points, ends included), ``"v"`` or ``"a,b,c"``.

    Raises ``ValueError`` (one line) for malformed or non-finite specs.
    """
    spec = spec.strip()
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise ValueError(f"{what}: expected LO:HI:N, got {spec!r}")
        lo, hi = _float(parts[0], what), _float(parts[1], what)
        try:
            k = int(parts[2])
        except ValueError:
            raise ValueError(f"{what}: N must be an integer >= 1, got {parts[2]!r}") from None
        if k < 1:
            raise ValueError(f"{what}: N must be an integer >= 1, got {parts[2]!r}")
        if hi < lo:
            raise ValueError(f"{what}: LO must not exceed HI, got {spec!r}")
        if k == 1 and lo != hi:
            raise ValueError(f"{what}: N = 1 needs LO = HI, got {spec!r}")
        return np.linspace(lo, hi, k)
    if not spec:
        raise ValueError(f"{what}: empty value")
    return np.array([_float(p, what) for p in spec.split(",")])


def parse_interval(spec: str, what: str = "interval") -> tuple[float, float]:
    """``"lo:hi"`` -> (lo, hi) with lo <= hi; a single number gives (v, v)."""
    parts = spec.strip().split(":")
    if len(parts) == 1:
        v = _float(parts[0], what)
        return v, v
    if len(parts) != 2:
        raise ValueError(f"{what}: expected LO:HI, got {spec!r}")
    lo, hi = _float(parts[0], what), _float(parts[1], what)
    if hi < lo:
        raise ValueError(f"{what}: LO must not exceed HI, got {spec!r}")
    return lo, hi


def parse_assignment(item: str, what: str = "--param") -> tuple[str, str]:
    """``"NAME=SPEC"`` -> (name, spec)."""
    if "=" not in item:
        raise ValueError(f"{what} expects NAME=VALUE, got {item!r}")
    k, v = item.split("=", 1)
    k = k.strip()
    if not k:
        raise ValueError(f"{what} expects NAME=VALUE, got {item!r}")
    return k, v.strip()

