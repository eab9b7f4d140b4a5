"""Elementary functions from correctly rounded IEEE operations only.

Every transcendental function a kernel needs (``exp``, ``expm1``, ``log``, ``tanh``,
``atan``, ``atan2``, ``acos``, ``hypot``, ``sin``/``cos``) is written here as a
:func:`gyrover._jit.kernel` built from ``+ - * /``, ``sqrt``, the exact operations
``floor``, ``rint``, ``abs``, ``copysign``, ``minimum``/``maximum``, comparisons and
:func:`gyrover._jit.where`; no library transcendental is called and no operation relies
on a fused multiply-add. IEEE 754 prescribes the bits of every one of these operations,
so the numpy engine (numpy ufuncs on arrays) and the numba engine (scalar machine code,
no ``fastmath``, hence no FMA contraction) compute the same bits on every CPU, whatever
SIMD width numpy dispatches to. numpy's own ``np.exp``, ``np.tanh``, ``np.arctan2``,
``np.hypot`` are SIMD approximations that differ from libm's (which numba calls) in the
last bit, and by CPU: that is why they are not used in kernels (see docs/numerics.md).

The algorithms are those of fdlibm (Sun Microsystems, 1993: ``e_exp.c``, ``s_expm1.c``,
``e_log.c``, ``s_tanh.c``, ``s_atan.c``, ``e_atan2.c``) with their coefficients, written
branch-free: every path is computed and the result selected with :func:`where`, so a
compiled loop over runs can use SIMD lanes. Where fdlibm reads or writes the exponent
bits of a double, :func:`_pow2_k` and :func:`_frexp_k` do it exactly: ``np.ldexp`` and
``np.frexp`` in numpy, a bit cast compiled on one run's floats, square-and-multiply and
exact scalings on arrays under numba (all exact, so the same results).
Maximum errors in ulp, measured against mpmath, are in docs/numerics.md
(``python benchmarks/ulp.py``).
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic, overload

from ._jit import kernel, where

__all__ = [
    "sat_k",
    "sincos_k", "sin_k", "cos_k", "exp_k", "expm1_k", "log_k", "tanh_k", "atan_k",
    "atan2_k", "acos_k", "hypot_k",
]

_INF = float("inf")
_NAN = float("nan")

# --------------------------------------------------------------------------- sin, cos
# Cody-Waite reduction by pi/2 (four-part constant, 26-bit parts: exact products for
# |k| < 2^27) and the fdlibm minimax polynomials on [-pi/4, pi/4]. About 1 ulp for
# |x| < 2e8 rad (degrading beyond).
_TWO_OVER_PI = 6.36619772367581382433e-01
_PIO2_1 = 1.5707963109016418  # 0x1.921fb5p+0: first 26 bits of pi/2
_PIO2_2 = 1.5893254712295857e-08  # 0x1.110b46p-26: next 26 bits
_PIO2_3 = 6.123233932053594e-17  # 0x1.1a6263p-54: next 26 bits
_PIO2_4 = 6.36831716351095e-25  # the rest, rounded
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@kernel
def sat_k(x, lim):
    """x limited to [-lim, lim] (lim may be inf: then x exactly). Only comparisons: exact."""
    return np.minimum(np.maximum(x, -lim), lim)


@kernel
def sincos_k(x):
    """(sin x, cos x) by one shared range reduction (fdlibm ``k_sin``/``k_cos`` kernels)."""
    k = np.rint(x * _TWO_OVER_PI)
    r = (((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3) - k * _PIO2_4
    z = r * r
    sp = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    cp = 1.0 - 0.5 * z + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    q = k - 4.0 * np.floor(0.25 * k)  # quadrant 0..3
    odd = (q == 1.0) | (q == 3.0)
    sn = where(odd, cp, sp)
    cs = where(odd, sp, cp)
    sn = where(x == 0.0, x, sn)  # sin(-0) = -0 (the reduction gives +0)
    return where(q >= 2.0, -sn, sn), where((q == 1.0) | (q == 2.0), -cs, cs)


@kernel
def sin_k(x):
    """sin x (the first output of :func:`sincos_k`)."""
    return sincos_k(x)[0]


@kernel
def cos_k(x):
    """cos x (the second output of :func:`sincos_k`)."""
    return sincos_k(x)[1]


# --------------------------------------------------------------------------- powers of 2
@kernel
def _bit(n, f, c):
    # one binary digit of n: f *= c if the digit is 1 (every product is an exact power of 2)
    h = np.floor(0.5 * n)
    return h, where(n - h - h != 0.0, f * c, f)


def _pow2_k(a):
    """2**a, exactly, for an integer-valued float with |a| <= 1023.

    numpy: ``np.ldexp(1, a)``, an exact scaling (IEEE 754 ``scaleB``). Compiled on a float
    (one run): the double's bits built from the integer (:func:`_pow2_nb`); on arrays:
    :func:`_pow2_sq_k` (square-and-multiply). All three are exact, so they give the same
    bits (tests/test_elementary.py and tests/test_perf_kernels.py check every a).
    """
    return np.ldexp(1.0, np.asarray(a).astype(np.int64))


@kernel
def _pow2_sq_k(a):
    """2**a, exactly, for an integer-valued float with |a| <= 1023 (square-and-multiply)."""
    n = np.abs(a)
    f = 1.0
    n, f = _bit(n, f, 2.0)
    n, f = _bit(n, f, 4.0)
    n, f = _bit(n, f, 16.0)
    n, f = _bit(n, f, 256.0)
    n, f = _bit(n, f, 65536.0)
    n, f = _bit(n, f, 4294967296.0)
    n, f = _bit(n, f, 1.8446744073709552e19)  # 2^64
    n, f = _bit(n, f, 3.402823669209385e38)  # 2^128
    n, f = _bit(n, f, 1.157920892373162e77)  # 2^256
    n, f = _bit(n, f, 1.3407807929942597e154)  # 2^512
    return where(a < 0.0, 1.0 / f, f)


@kernel
def _scale2_k(y, k):
    """y * 2**k for integer-valued k in [-1076, 1024], with one rounding (like ldexp).

    2**k is split as 2**a * 2**b, a = floor(k/2), b = k - a in {a, a+1}: both factors
    are normal doubles, ``y * 2**a`` is exact for y near 1, and only the second product
    rounds (into the subnormal range, if the result is there).
    """
    a = np.floor(0.5 * k)
    pa = _pow2_k(a)
    return (y * pa) * where(k - a > a, pa + pa, pa)


@kernel
def _frexp_step(x, e, c, ic, lo, d):
    # one digit of the binary exponent: x >= c = 2^d -> x / c; x < lo = 2^(1-d) -> x * c
    up = x >= c
    dn = x < lo
    return x * where(up, ic, where(dn, c, 1.0)), e + where(up, d, where(dn, -d, 0.0))


def _frexp_k(x):
    """(m, e) with x = m * 2**e, m in [1, 2), for finite x > 0.

    numpy: ``np.frexp`` (exact; subnormals scaled up first, as everywhere here). Compiled
    on a float: the exponent and mantissa fields of the double's bits (:func:`_frexp_nb`);
    on arrays: :func:`_frexp_sc_k` (exact scalings). (m, e) is unique, so all three give
    the same bits (tests/test_elementary.py, tests/test_perf_kernels.py).
    """
    sub = x < 2.2250738585072014e-308
    m, e = np.frexp(x * where(sub, 18014398509481984.0, 1.0))  # 2^54; m in [0.5, 1)
    return m + m, (e - 1).astype(np.float64) + where(sub, -54.0, 0.0)


@kernel
def _frexp_sc_k(x):
    """(m, e) with x = m * 2**e, m in [1, 2), for finite x > 0 (exact scalings)."""
    sub = x < 2.2250738585072014e-308  # subnormal: scale up first
    m = x * where(sub, 18014398509481984.0, 1.0)  # 2^54
    e = where(sub, -54.0, 0.0)
    m, e = _frexp_step(m, e, 1.3407807929942597e154, 7.458340731200207e-155,
                       1.4916681462400413e-154, 512.0)
    m, e = _frexp_step(m, e, 1.157920892373162e77, 8.636168555094445e-78,
                       1.727233711018889e-77, 256.0)
    m, e = _frexp_step(m, e, 3.402823669209385e38, 2.938735877055719e-39,
                       5.877471754111438e-39, 128.0)
    m, e = _frexp_step(m, e, 1.8446744073709552e19, 5.421010862427522e-20,
                       1.0842021724855044e-19, 64.0)
    m, e = _frexp_step(m, e, 4294967296.0, 2.3283064365386963e-10,
                       4.656612873077393e-10, 32.0)
    m, e = _frexp_step(m, e, 65536.0, 1.52587890625e-05,
                       3.0517578125e-05, 16.0)
    m, e = _frexp_step(m, e, 256.0, 0.00390625,
                       0.0078125, 8.0)
    m, e = _frexp_step(m, e, 16.0, 0.0625,
                       0.125, 4.0)
    m, e = _frexp_step(m, e, 4.0, 0.25,
                       0.5, 2.0)
    m, e = _frexp_step(m, e, 2.0, 0.5,
                       1.0, 1.0)
    return m, e


@intrinsic
def _as_bits(typingctx, x):
    """The int64 whose bits are those of the float64 ``x`` (a bit cast, no rounding)."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _from_bits(typingctx, b):
    """The float64 whose bits are those of the int64 ``b`` (a bit cast, no rounding)."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


_EXP_BIAS = 1023
_MANT_BITS = 52
_MANT_MASK = (1 << 52) - 1


@overload(_pow2_k)
def _pow2_nb(a):
    if isinstance(a, types.Float):
        def impl(a):
            n = np.int64(a)
            # normal: biased exponent n + 1023 in [1, 2046]; a = -1023: the subnormal 2^-1023
            b = where(n >= 1 - _EXP_BIAS, (n + _EXP_BIAS) << _MANT_BITS,
                      np.int64(1) << np.int64(_MANT_BITS - 1))
            return _from_bits(b)

        return impl
    return lambda a: _pow2_sq_k(a)


@overload(_frexp_k)
def _frexp_nb(x):
    if isinstance(x, types.Float):
        def impl(x):
            sub = x < 2.2250738585072014e-308  # subnormal: scale up first (exact)
            b = _as_bits(x * where(sub, 18014398509481984.0, 1.0))  # 2^54
            e = np.float64((b >> _MANT_BITS) - _EXP_BIAS) + where(sub, -54.0, 0.0)
            m = _from_bits((b & _MANT_MASK) | (np.int64(_EXP_BIAS) << _MANT_BITS))
            return m, e

        return impl
    return lambda x: _frexp_sc_k(x)


# --------------------------------------------------------------------------- exp, expm1
_LN2_HI = 6.93147180369123816490e-01  # 0x3fe62e42fee00000: k * _LN2_HI exact for |k| < 2^11
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
_EXP_OVER = 7.09782712893383973096e02  # exp(x) overflows above
_EXP_UNDER = -7.45133219101941108420e02  # exp(x) rounds to 0 below
_P1, _P2, _P3 = 1.66666666666666019037e-01, -2.77777777770155933842e-03, 6.61375632143793436117e-05
_P4, _P5 = -1.65339022054652515390e-06, 4.13813679705723846039e-08


@kernel
def exp_k(x):
    """e**x (fdlibm ``e_exp.c``: reduction x = k ln2 + r, |r| <= ln2/2, Remez on r).

    Used for the Stribeck term of eq. (29) (:func:`gyrover.hardware.kernels.friction_k`).
    """
    xc = np.minimum(np.maximum(x, -746.0), _EXP_OVER)  # keeps k in range
    xc = where(x == x, xc, 0.0)  # NaN: computed on 0, returned as NaN below
    k = np.rint(xc * _INV_LN2)
    hi = xc - k * _LN2_HI
    lo = k * _LN2_LO
    r = hi - lo
    t = r * r
    c = r - t * (_P1 + t * (_P2 + t * (_P3 + t * (_P4 + t * _P5))))
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
    y = _scale2_k(y, k)
    return where(x > _EXP_OVER, _INF, where(x < _EXP_UNDER, 0.0, where(x == x, y, x)))


_Q1, _Q2, _Q3 = -3.33333333333331316428e-02, 1.58730158725481460165e-03, -7.93650757867487942473e-05
_Q4, _Q5 = 4.00821782732936239552e-06, -2.01099218183624371326e-07


@kernel
def expm1_k(x):
    """e**x - 1, accurate near 0 (fdlibm ``s_expm1.c``, every case selected by ``where``)."""
    xc = np.minimum(np.maximum(x, -60.0), _EXP_OVER)  # below -56 ln2 the result is -1
    xc = where(x == x, xc, 0.0)  # NaN: computed on 0, returned as NaN below
    k = where(np.abs(xc) > 0.34657359027997264, np.rint(xc * _INV_LN2), 0.0)
    hi = xc - k * _LN2_HI
    lo = k * _LN2_LO
    r = hi - lo
    c = (hi - r) - lo
    hfx = 0.5 * r
    hxs = r * hfx
    r1 = 1.0 + hxs * (_Q1 + hxs * (_Q2 + hxs * (_Q3 + hxs * (_Q4 + hxs * _Q5))))
    t = 3.0 - r1 * hfx
    e = hxs * ((r1 - t) / (6.0 - r * t))
    y0 = r - (r * e - hxs)  # k == 0
    e = (r * (e - c) - c) - hxs
    ym1 = 0.5 * (r - e) - 0.5  # k == -1
    yp1 = where(r < -0.25, -2.0 * (e - (r + 0.5)), 1.0 + 2.0 * (r - e))  # k == 1
    kk = np.minimum(np.maximum(k, 0.0), 60.0)  # only used for 2 <= k <= 56
    p2mk = 1.0 / _pow2_k(kk)
    y_mid = _scale2_k((1.0 - p2mk) - (e - r), k)  # 2 <= k < 20
    y_hi = _scale2_k((r - (e + p2mk)) + 1.0, k)  # 20 <= k <= 56
    y_far = _scale2_k(1.0 - (e - r), k) - 1.0  # k <= -2 or k > 56
    y = where(k == 0.0, y0, where(k == -1.0, ym1, where(k == 1.0, yp1, y_far)))
    y = where((k >= 2.0) & (k < 20.0), y_mid, where((k >= 20.0) & (k <= 56.0), y_hi, y))
    return where(x > _EXP_OVER, _INF, where(x == x, y, x))


# --------------------------------------------------------------------------- log
_SQRT2 = 1.4142135623730951
_LG1, _LG2, _LG3 = 6.666666666666735130e-01, 3.999999999940941908e-01, 2.857142874366239149e-01
_LG4, _LG5, _LG6 = 2.222219843214978396e-01, 1.818357216161805012e-01, 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01


@kernel
def log_k(x):
    """Natural logarithm (fdlibm ``e_log.c``: x = 2**k (1 + f), log(1+f) by s = f/(2+f)).

    Used for the Box-Muller normal draws of :func:`gyrover._rng.normal_k`.
    """
    ok = (x > 0.0) & (x < _INF)
    m, k = _frexp_k(where(ok, x, 1.0))
    big = m > _SQRT2
    m = where(big, 0.5 * m, m)
    k = where(big, k + 1.0, k)
    f = m - 1.0
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    R = t2 + t1
    hfsq = 0.5 * f * f
    # fdlibm keeps the 0.5 f^2 split for the mantissas 1.38..1.42 (large |f|)
    wide = (f >= 0.37999916076660156) | (f <= -0.29000043869018555)
    y_h = k * _LN2_HI - ((hfsq - (s * (hfsq + R) + k * _LN2_LO)) - f)
    y_s = k * _LN2_HI - ((s * (f - R) - k * _LN2_LO) - f)
    y = where(wide, y_h, y_s)
    y = where(x == _INF, _INF, where(x == 0.0, -_INF, y))
    return where(x >= 0.0, y, _NAN)  # negative or NaN


# --------------------------------------------------------------------------- tanh
@kernel
def tanh_k(x):
    """Hyperbolic tangent (fdlibm ``s_tanh.c``: from expm1 of -2|x| or 2|x|)."""
    ax = np.minimum(np.abs(x), 22.0)  # tanh(22) rounds to 1
    one_up = ax >= 1.0
    t = expm1_k(where(one_up, 2.0 * ax, -2.0 * ax))
    z = where(one_up, 1.0 - 2.0 / (t + 2.0), -t / (t + 2.0))
    return np.copysign(where(ax >= 22.0, 1.0, z), x)


# --------------------------------------------------------------------------- atan, atan2
_ATAN_HI = (4.63647609000806093515e-01, 7.85398163397448278999e-01,
            9.82793723247329054082e-01, 1.57079632679489655800e00)
_ATAN_LO = (2.26987774529616870924e-17, 3.06161699786838301793e-17,
            1.39033110312309984516e-17, 6.12323399573676603587e-17)
_AT0, _AT1 = 3.33333333333329318027e-01, -1.99999999998764832476e-01
_AT2 = 1.42857142725034663711e-01
_AT3, _AT4 = -1.11111104054623557880e-01, 9.09088713343650656196e-02
_AT5 = -7.69187620504482999495e-02
_AT6, _AT7 = 6.66107313738753120669e-02, -5.83357013379057348645e-02
_AT8 = 4.97687799461593236017e-02
_AT9, _AT10 = -3.65315727442169155270e-02, 1.62858201153657823623e-02


@kernel
def atan_k(x):
    """Arc tangent in (-pi/2, pi/2) (fdlibm ``s_atan.c``: four reduction intervals)."""
    ax = np.abs(x)
    i0 = ax < 0.4375
    i1 = ax < 0.6875
    i2 = ax < 1.1875
    i3 = ax < 2.4375
    am = where(i3, ax, 0.0)  # the unused branches must not overflow
    num = where(i0, ax, where(i1, 2.0 * am - 1.0, where(i2, am - 1.0, where(i3, am - 1.5, -1.0))))
    den = where(i0, 1.0, where(i1, 2.0 + am, where(i2, am + 1.0, where(i3, 1.0 + 1.5 * am, ax))))
    xr = num / den
    z = xr * xr
    w = z * z
    s1 = z * (_AT0 + w * (_AT2 + w * (_AT4 + w * (_AT6 + w * (_AT8 + w * _AT10)))))
    s2 = w * (_AT1 + w * (_AT3 + w * (_AT5 + w * (_AT7 + w * _AT9))))
    hi = where(i1, _ATAN_HI[0], where(i2, _ATAN_HI[1], where(i3, _ATAN_HI[2], _ATAN_HI[3])))
    lo = where(i1, _ATAN_LO[0], where(i2, _ATAN_LO[1], where(i3, _ATAN_LO[2], _ATAN_LO[3])))
    zr = where(i0, xr - xr * (s1 + s2), hi - ((xr * (s1 + s2) - lo) - xr))
    return np.copysign(zr, x)


_PI = 3.1415926535897931160e00
_PI_LO = 1.2246467991473531772e-16
_PIO2 = 1.5707963267948965580e00
_TWOM60 = 8.673617379884035e-19  # 2^-60


@kernel
def atan2_k(y, x):
    """Angle of the point (x, y) in [-pi, pi], C99 special cases (fdlibm ``e_atan2.c``)."""
    ax = np.abs(x)
    ay = np.abs(y)
    # |y/x| > 2^60 (also x = 0 < |y|, and y = inf > x): the angle rounds to +-pi/2
    steep = (ay * _TWOM60 > ax) | ((ax == 0.0) & (ay > 0.0))
    both_inf = (ax == _INF) & (ay == _INF)
    one = steep | both_inf  # the quotient is replaced by 1: no overflow, no 0/0, inf/inf
    z = atan_k(where(one, 1.0, ay) / where(one | (ax == 0.0), 1.0, ax))
    r = where(np.copysign(1.0, x) < 0.0, _PI - (z - _PI_LO), z)
    return np.copysign(where(steep, _PIO2, r), y)


@kernel
def acos_k(x):
    """Arc cosine in [0, pi] as atan2(sqrt((1 - x)(1 + x)), x); NaN outside [-1, 1]."""
    inside = np.abs(x) <= 1.0
    c = where(inside, x, 0.0)
    return where(inside, atan2_k(np.sqrt((1.0 - c) * (1.0 + c)), c), _NAN)


# --------------------------------------------------------------------------- hypot
@kernel
def hypot_k(x, y):
    """sqrt(x**2 + y**2) without overflow or underflow (scaled by exact powers of 2)."""
    ax = np.abs(x)
    ay = np.abs(y)
    a = np.maximum(ax, ay)
    b = np.minimum(ax, ay)
    big = a > 3.273390607896142e150  # 2^500
    small = a < 3.054936363499605e-151  # 2^-500
    # 2^-600 and 2^600
    sc = where(big, 2.409919865102884e-181, where(small, 4.149515568880993e180, 1.0))
    isc = where(big, 4.149515568880993e180, where(small, 2.409919865102884e-181, 1.0))
    a = a * sc
    b = b * sc
    r = np.sqrt(a * a + b * b) * isc
    return where((ax == _INF) | (ay == _INF), _INF, r)
