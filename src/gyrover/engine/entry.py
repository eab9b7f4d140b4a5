"""Running a compiled engine: its entry points, the LLVM options it is compiled with,
and the threads that run disjoint ranges of its runs."""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

__all__ = ["Engine", "LLVM_OPTIONS", "LANE_LLVM_OPTIONS", "run_entry", "compile_entry"]

#: LLVM options the engines are compiled with: inline the kernels into the loops (numba's
#: default threshold leaves the law and the plant as calls, and a loop with a call is not
#: vectorised; the per-run engines run 10-40 % faster too, for the same compile time).
#: Set only while an engine compiles; the last entry restores LLVM's -O3 default.
LLVM_OPTIONS = ("-inline-threshold=10000", "-inline-threshold=250")

#: (set, restore) pairs of LLVM options the generic lane engines add while they compile
#: (:attr:`Engine.llvm_options`): no runtime unrolling. numba optimises every kernel on
#: its own (-O3) before inlining it; a loop over a view's components, its trip count
#: unknown there, is then runtime-unrolled and its remainder loop marked "unroll
#: disable", so once inlined into a lane loop (trip count now a constant) it is not
#: unrolled away and the lane loop, no longer innermost, is not vectorised (measured:
#: 4 zmm instructions in the position/improved lane engine with runtime unrolling,
#: 2,009 without). The
#: restore value is LLVM's choice for x86 CPUs with a loop buffer (BasicTTI: runtime
#: unrolling on); the option changes no result (no fast-math), only the code's shape.
#: And a higher inlining threshold: the hardware robot's observe (sensors, Philox noise,
#: estimator) stays a call at 10,000, and a lane loop with a call is not vectorised.
LANE_LLVM_OPTIONS = (("-unroll-runtime=false", "-unroll-runtime=true"),
                     ("-inline-threshold=100000", LLVM_OPTIONS[-1]))

_COMPILE_LOCK = threading.Lock()


@dataclass(frozen=True)
class Engine:
    """A compiled entry ``fn(lo, hi, *args)`` over runs (``lanes = 1``) or blocks of
    ``lanes`` runs, and, for the lane driver, ``small(*args)`` for batches smaller than a
    block; ``kind`` is ``"per-run"`` or ``"lanes"``."""

    fn: Callable
    lanes: int = 1
    small: Callable | None = None
    kind: str = "per-run"
    #: further LLVM options while this engine compiles, as (set, reset) pairs
    llvm_options: tuple[tuple[str, str], ...] = ()


def compile_entry(eng: Engine, n: int, args: tuple) -> None:
    """Compile ``eng``'s entry for ``args`` (as :func:`run_entry` would) without running
    it: for code generated for another CPU than this one (its machine code inspected,
    never executed; ``NUMBA_CPU_NAME`` and ``NUMBA_CPU_FEATURES``)."""
    import llvmlite.binding as llvm
    import numba

    fn = eng.small if eng.small is not None and n < eng.lanes else eng.fn
    full = args if fn is eng.small else (0, 0, *args)
    with _COMPILE_LOCK:
        try:
            for o in LLVM_OPTIONS[:-1] + tuple(on for on, _ in eng.llvm_options):
                llvm.set_option("gyrover", o)
            fn.compile(tuple(numba.typeof(a) for a in full))
        finally:
            for o in (LLVM_OPTIONS[-1],) + tuple(off for _, off in eng.llvm_options):
                llvm.set_option("gyrover", o)


def _call(fn, *args, options: tuple[tuple[str, str], ...] = ()):
    """Call a compiled function and return its result; the first call (which compiles it
    or loads it from the cache) runs with :data:`LLVM_OPTIONS` and ``options`` (pairs of
    an option and the setting that restores LLVM's default) set."""
    if fn.signatures:
        return fn(*args)
    import llvmlite.binding as llvm

    with _COMPILE_LOCK:
        try:
            for o in LLVM_OPTIONS[:-1] + tuple(on for on, _ in options):
                llvm.set_option("gyrover", o)
            return fn(*args)
        finally:
            for o in (LLVM_OPTIONS[-1],) + tuple(off for _, off in options):
                llvm.set_option("gyrover", o)


def run_entry(eng: Engine, n: int, args: tuple) -> None:
    """Run ``eng`` over ``n`` runs: ranges of its blocks (``eng.lanes`` runs each) on
    ``numba.get_num_threads()`` threads."""
    if eng.small is not None and n < eng.lanes:
        _call(eng.small, *args, options=eng.llvm_options)
        return
    import numba

    nb = (n + eng.lanes - 1) // eng.lanes
    _call(eng.fn, 0, 0, *args, options=eng.llvm_options)  # compile (or load) only
    nt = min(numba.get_num_threads(), nb)
    if nt <= 1:
        eng.fn(0, nb, *args)
        return
    step = max(1, nb // (8 * nt))  # small ranges balance runs that end early
    with ThreadPoolExecutor(nt) as ex:
        for f in [ex.submit(eng.fn, lo, min(lo + step, nb), *args) for lo in range(0, nb, step)]:
            f.result()
