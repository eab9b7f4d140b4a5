"""The vector width the compiled engines use.

On CPUs with AVX-512, LLVM's tuning for them prefers 256-bit vectors (4 doubles); the
lane driver's loops then run on ymm registers. With ``GYROVER_VECTOR_WIDTH=512`` (the
default on such CPUs) the engine asks numba for the host's own CPU features minus that
preference (``-prefer-256-bit``) before numba builds its code generator, and LLVM
emits zmm code (8 doubles per instruction). ``GYROVER_VECTOR_WIDTH=256`` keeps LLVM's
choice. The results do not depend on it: no fast-math, so every lane computes the same
IEEE operations at any width (tests/test_perf_kernels.py compares the lane and per-run
drivers bit for bit). A user's own ``NUMBA_CPU_FEATURES`` always wins.

This sets numba's process-wide ``config.CPU_FEATURES`` (it has no per-function
setting); it has an effect only if it runs before numba builds its code generator, the
first time anything compiles or a cached function is declared. So :mod:`gyrover._jit`,
which every module with kernels imports, applies it on import: a module that declares a
cached dispatcher at import time (:func:`gyrover.full.model.rhs_compiled`) would
otherwise fix the features first (tests/test_isa.py imports every module and checks).
"""

from __future__ import annotations

import os

import llvmlite.binding as llvm
import numba

__all__ = ["configure", "vector_width_setting"]


def vector_width_setting() -> str:
    """``"512"`` or ``"256"`` from ``$GYROVER_VECTOR_WIDTH`` (default 512)."""
    v = os.environ.get("GYROVER_VECTOR_WIDTH", "512").strip()
    if v not in ("256", "512"):
        raise ValueError(f"GYROVER_VECTOR_WIDTH must be 256 or 512, got {v!r}")
    return v


def configure() -> str | None:
    """Apply the setting; returns the feature string given to numba, or None if left
    alone (no AVX-512, width 256, or the user's own NUMBA_CPU_FEATURES)."""
    if os.environ.get("NUMBA_CPU_FEATURES") or vector_width_setting() == "256":
        return None
    if numba.config.CPU_FEATURES:  # set by someone else already
        return None
    feats = llvm.get_host_cpu_features().flatten()
    if "+avx512f" not in feats.split(","):
        return None
    numba.config.CPU_FEATURES = feats + ",-prefer-256-bit"
    return numba.config.CPU_FEATURES
