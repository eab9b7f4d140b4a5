"""Accuracy of gyrover's elementary functions (src/gyrover/elementary.py) in ulp.

    python benchmarks/ulp.py              # 10^6 random arguments per function (tens of minutes)
    python benchmarks/ulp.py --n 10000    # quick

For every function, draws ``n`` random doubles (fixed seed) split evenly over its argument
ranges (the ranges that occur in the kernels, and wider ones), evaluates
the kernel with the numpy engine (arrays) and with numba (a compiled scalar loop), checks
that both give the same bits, and measures the error of the result against mpmath at
80-bit precision, in units in the last place of the exact result (the spacing of
doubles at that value; 2^-1074 in the subnormal range). Edge cases (+-0, tiny, huge,
+-inf, NaN) are compared with C99 (Python's ``math``, which calls the platform's libm)
for their exact special values and measured like the others. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable

import mpmath
import numpy as np
from numba import njit

from gyrover import elementary as el

mpmath.mp.prec = 80  # 27 bits beyond double: the error is measured to ~1e-8 ulp


def _log_uniform(
    rng: np.random.Generator, n: int, lo: float, hi: float, signed: bool
) -> np.ndarray:
    x = np.exp(rng.uniform(math.log(lo), math.log(hi), n))
    return x * rng.choice([-1.0, 1.0], n) if signed else x


# name -> (kernel, numba scalar loop, mpmath reference, C99 reference, arity)
def _nb1(k: Callable) -> Callable:
    @njit(cache=False)
    def loop(x):
        out = np.empty_like(x)
        for i in range(x.size):
            out[i] = k(x[i])
        return out

    return loop


def _nb2(k: Callable) -> Callable:
    @njit(cache=False)
    def loop(y, x):
        out = np.empty_like(x)
        for i in range(x.size):
            out[i] = k(y[i], x[i])
        return out

    return loop


def _sin(x):
    return el.sincos_k(x)[0]


def _cos(x):
    return el.sincos_k(x)[1]


def _c99_log(x: float) -> float:
    return -math.inf if x == 0.0 else math.log(x)  # C99: pole at +-0 (math raises)


FUNCS: dict[str, tuple] = {
    "sin": (el.sin_k, mpmath.sin, math.sin, 1),
    "cos": (el.cos_k, mpmath.cos, math.cos, 1),
    "exp": (el.exp_k, mpmath.exp, math.exp, 1),
    "expm1": (el.expm1_k, mpmath.expm1, math.expm1, 1),
    "log": (el.log_k, mpmath.log, _c99_log, 1),
    "tanh": (el.tanh_k, mpmath.tanh, math.tanh, 1),
    "atan": (el.atan_k, mpmath.atan, math.atan, 1),
    "atan2": (el.atan2_k, mpmath.atan2, math.atan2, 2),
    "acos": (el.acos_k, mpmath.acos, math.acos, 1),
    "hypot": (el.hypot_k, mpmath.hypot, math.hypot, 2),
}

# (function, range label, sampler(rng, n) -> tuple of argument arrays)
RANGES: list[tuple[str, str, Callable]] = [
    ("sin", "[-pi, pi]", lambda r, n: (r.uniform(-math.pi, math.pi, n),)),
    ("sin", "[-2000, 2000]", lambda r, n: (r.uniform(-2000, 2000, n),)),
    ("cos", "[-pi, pi]", lambda r, n: (r.uniform(-math.pi, math.pi, n),)),
    ("cos", "[-2000, 2000]", lambda r, n: (r.uniform(-2000, 2000, n),)),
    ("exp", "[-745, 0]", lambda r, n: (r.uniform(-745, 0, n),)),
    ("exp", "[-745, 709.7]", lambda r, n: (r.uniform(-745, 709.7, n),)),
    ("exp", "|x| in [1e-20, 1]", lambda r, n: (_log_uniform(r, n, 1e-20, 1.0, True),)),
    ("expm1", "[-44, 44]", lambda r, n: (r.uniform(-44, 44, n),)),
    ("expm1", "|x| in [1e-20, 1]", lambda r, n: (_log_uniform(r, n, 1e-20, 1.0, True),)),
    ("log", "(0, 1) uniform", lambda r, n: (r.uniform(0, 1, n) + 2.0**-60,)),
    (
        "log",
        "[2^-1074, 1e308] log-uniform",
        lambda r, n: (_log_uniform(r, n, 5e-324, 1e308, False),),
    ),
    ("log", "[0.5, 2]", lambda r, n: (r.uniform(0.5, 2.0, n),)),
    ("tanh", "[-25, 25]", lambda r, n: (r.uniform(-25, 25, n),)),
    ("tanh", "|x| in [1e-20, 2]", lambda r, n: (_log_uniform(r, n, 1e-20, 2.0, True),)),
    ("atan", "|x| in [1e-20, 1e20]", lambda r, n: (_log_uniform(r, n, 1e-20, 1e20, True),)),
    ("atan", "[-4, 4]", lambda r, n: (r.uniform(-4, 4, n),)),
    ("atan2", "x, y in [-10, 10]", lambda r, n: (r.uniform(-10, 10, n), r.uniform(-10, 10, n))),
    (
        "atan2",
        "|x|, |y| in [1e-150, 1e150]",
        lambda r, n: (
            _log_uniform(r, n, 1e-150, 1e150, True),
            _log_uniform(r, n, 1e-150, 1e150, True),
        ),
    ),
    ("acos", "[-1, 1]", lambda r, n: (r.uniform(-1, 1, n),)),
    (
        "acos",
        "1 - |x| in [1e-16, 1e-3]",
        lambda r, n: ((1.0 - _log_uniform(r, n, 1e-16, 1e-3, False)) * r.choice([-1.0, 1.0], n),),
    ),
    (
        "hypot",
        "x, y in [-1000, 1000]",
        lambda r, n: (r.uniform(-1e3, 1e3, n), r.uniform(-1e3, 1e3, n)),
    ),
    (
        "hypot",
        "|x|, |y| in [1e-300, 1e300]",
        lambda r, n: (
            _log_uniform(r, n, 1e-300, 1e300, True),
            _log_uniform(r, n, 1e-300, 1e300, True),
        ),
    ),
]

_TINY, _HUGE = 5e-324, 1.7976931348623157e308
_SPECIAL1 = [
    0.0,
    -0.0,
    _TINY,
    -_TINY,
    1e-310,
    -1e-310,
    2.2250738585072014e-308,
    1e-200,
    -1e-200,
    1.0,
    -1.0,
    0.5,
    -0.5,
    2.0,
    700.0,
    -700.0,
    709.78,
    -745.0,
    1e300,
    -1e300,
    _HUGE,
    -_HUGE,
    1.5e8,
    -1.5e8,
    math.inf,
    -math.inf,
    math.nan,
]
_TRIG_MAX = 2e8  # sincos_k's reduction is accurate below (docs/numerics.md); inf -> NaN is checked
_SPECIAL2 = [0.0, -0.0, _TINY, -_TINY, 1.0, -1.0, 1e300, -1e300, math.inf, -math.inf, math.nan]


def ulp_of(v: mpmath.mpf) -> mpmath.mpf:
    """Spacing of doubles at the (exact) value v."""
    if v == 0:
        return mpmath.ldexp(1, -1074)
    e = mpmath.frexp(v)[1]  # |v| = m 2^e, m in [1/2, 1): the spacing is 2^(e - 53)
    return mpmath.ldexp(1, max(e - 53, -1074))


def ulp_error(got: float, exact: mpmath.mpf) -> float:
    """|got - exact| in ulp of exact; inf if got is not finite while exact is."""
    if not math.isfinite(got):
        return math.inf
    if abs(exact) > _HUGE:  # exact beyond the largest double: overflow to inf is right
        return math.inf
    return float(abs(mpmath.mpf(got) - exact) / ulp_of(exact))


def evaluate(name: str, args: tuple[np.ndarray, ...]) -> np.ndarray:
    """Numpy-engine values of the kernel ``name``; asserts the numba engine's are the same bits."""
    k = FUNCS[name][0]
    with np.errstate(all="ignore"):
        a = np.asarray(k(*args), dtype=float)
    b = (_nb1(k) if len(args) == 1 else _nb2(k))(*args)
    if not np.array_equal(a.view(np.int64), b.view(np.int64)):
        bad = np.flatnonzero(a.view(np.int64) != b.view(np.int64))[0]
        raise AssertionError(
            f"{name}: numpy {a[bad]!r} != numba {b[bad]!r} at {[x[bad] for x in args]}"
        )
    return a


def measure(name: str, args: tuple[np.ndarray, ...]) -> tuple[float, float]:
    """(max ulp, mean ulp) of kernel ``name`` over the argument arrays."""
    got = evaluate(name, args)
    ref = FUNCS[name][1]
    errs = np.array(
        [
            ulp_error(float(g), ref(*(mpmath.mpf(float(a[i])) for a in args)))
            for i, g in enumerate(got)
        ]
    )
    return float(errs.max()), float(errs.mean())


def special_cases(name: str) -> tuple[float, list[str]]:
    """(max ulp over finite special arguments, mismatches with C99 special values)."""
    k, ref, c99, arity = FUNCS[name]
    one = [
        x
        for x in _SPECIAL1
        if name not in ("sin", "cos") or not (math.isfinite(x) and abs(x) >= _TRIG_MAX)
    ]
    pts = [(x,) for x in one] if arity == 1 else [(y, x) for y in _SPECIAL2 for x in _SPECIAL2]
    cols = tuple(np.array([p[j] for p in pts]) for j in range(arity))
    got = evaluate(name, cols)
    worst, bad = 0.0, []
    for p, g in zip(pts, got, strict=True):
        try:
            want = c99(*p)
        except (ValueError, OverflowError) as exc:  # math raises where C returns NaN / inf
            want = math.inf if isinstance(exc, OverflowError) else math.nan
        g = float(g)
        if math.isnan(want) or math.isinf(want) or want == 0.0:
            same = (math.isnan(g) and math.isnan(want)) or (
                g == want and math.copysign(1, g) == math.copysign(1, want)
            )
            if not same:
                bad.append(f"{name}{p} = {g!r}, C99 {want!r}")
            continue
        if 0.0 in p and g == want and math.copysign(1, g) == math.copysign(1, want):
            continue  # C99's value exactly (mpmath has no signed zero: atan2(0, -0) = pi)
        # an infinite argument's exact result is the limit: evaluate at +-10^400
        big = [
            mpmath.mpf(a)
            if math.isfinite(a)
            else mpmath.mpf(math.copysign(1, a)) * mpmath.mpf("1e400")
            for a in p
        ]
        worst = max(worst, ulp_error(g, ref(*big)))
    return worst, bad


def table(n: int, seed: int = 20261216):
    """Yield rows (function, range, n, max ulp, mean ulp); then one edge-case row per function.

    Raises AssertionError if an edge case's special value (NaN, inf, signed zero) differs
    from C99's, or if the numpy and numba engines differ in any bit.
    """
    rng = np.random.default_rng(seed)
    for name, label, sampler in RANGES:
        m = -(-n // sum(r[0] == name for r in RANGES))  # n per function, split over its ranges
        mx, mean = measure(name, sampler(rng, m))
        yield name, label, m, mx, mean
    for name in FUNCS:
        mx, bad = special_cases(name)
        if bad:
            raise AssertionError("; ".join(bad))
        yield name, "edge cases (C99 specials exact)", 0, mx, math.nan


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000, help="random arguments per function")
    ap.add_argument("--seed", type=int, default=20261216)
    a = ap.parse_args(argv)
    print("| function | arguments | n | max error (ulp) | mean error (ulp) |")
    print("|---|---|---:|---:|---:|")
    for name, label, n, mx, mean in table(a.n, a.seed):
        ns = str(n) if n else "-"
        ms = f"{mean:.3f}" if math.isfinite(mean) else "-"
        print(f"| {name} | {label} | {ns} | {mx:.3f} | {ms} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
