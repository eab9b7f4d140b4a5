"""The Prop. 1 closed loop as a plain Python loop (``math`` on floats, no numpy).

The reference point of the benchmark table: same plant (eq. 1 with eq. 17), same law
(eqs. 8-9, corrected h's, computed torque of eqs. 3-5), 1 ms zero-order hold, one RK4
step per sample, fall check on beta.
"""

from __future__ import annotations

import math


def rollout(p, s0, *, duration: float, h: float = 1e-3, k1: float = 1.0, k2: float = 1.0,
            h3_min: float = 1e-6, beta_min: float = 0.3) -> tuple[list[float], int]:
    """Simulate one run; returns (final state, number of steps taken)."""
    m, R, Ix, Iz, g = p
    mR2 = m * R * R
    J, M22, K, I2 = Iz + mR2, Ix + mR2, Iz - Ix + mR2, Iz + 2.0 * mR2
    Gm, Im, Jm = m * g * R / M22, K / M22, J / M22
    sgn = 1.0 if s0[5] > 0 else -1.0

    def deriv(s, u1, u2):
        a, b, ad, bd, gd = s[2], s[3], s[5], s[6], s[7]
        sb, cb = math.sin(b), math.cos(b)
        M11, M13 = Ix * sb * sb + J * cb * cb, J * cb
        n1 = K * 2.0 * sb * cb * ad * bd + Iz * sb * bd * gd
        n2 = -m * g * R * cb - J * sb * ad * gd - K * cb * sb * ad * ad
        n3 = I2 * sb * ad * bd
        f1, f3 = n1 + u1, n3 + u2
        det = M11 * J - M13 * M13
        return [R * gd * math.cos(a), R * gd * math.sin(a), ad, bd, gd,
                (J * f1 - M13 * f3) / det, n2 / M22, (M11 * f3 - M13 * f1) / det]

    s = list(s0)
    n = int(round(duration / h))
    for k in range(n):
        b, ad, bd, gd = s[3], s[5], s[6], s[7]
        sb, cb = math.sin(b), math.cos(b)
        e = b - 0.5 * math.pi
        edd = -Gm * cb - Im * cb * sb * ad * ad - Jm * sb * ad * gd
        z2 = bd + e
        z3 = edd + (1.0 + k1) * z2
        V = 0.5 * (e * e + z2 * z2 + z3 * z3)
        u5 = -(ad - sgn * math.sqrt(math.sqrt(k2 * V)))
        h1 = Gm * sb - Im * (cb * cb - sb * sb) * ad * ad - Jm * cb * ad * gd
        h2 = -Im * 2.0 * sb * cb * ad - Jm * sb * gd
        h3 = -Jm * sb * ad
        if abs(h3) < h3_min:
            h3 = h3_min if h3 >= 0 else -h3_min
        u6 = -((2 + k1) * e + (3 + 2 * k1) * bd + (2 + k1) * edd + h1 * bd + h2 * u5) / h3
        M11, M13 = Ix * sb * sb + J * cb * cb, J * cb
        u1 = M11 * u5 + M13 * u6 - (K * 2.0 * sb * cb * ad * bd + Iz * sb * bd * gd)
        u2 = M13 * u5 + J * u6 - I2 * sb * ad * bd
        d1 = deriv(s, u1, u2)
        d2 = deriv([x + 0.5 * h * d for x, d in zip(s, d1, strict=True)], u1, u2)
        d3 = deriv([x + 0.5 * h * d for x, d in zip(s, d2, strict=True)], u1, u2)
        d4 = deriv([x + h * d for x, d in zip(s, d3, strict=True)], u1, u2)
        s = [x + (h / 6.0) * (a + 2.0 * b_ + 2.0 * c + d)
             for x, a, b_, c, d in zip(s, d1, d2, d3, d4, strict=True)]
        if not beta_min < s[3] < math.pi - beta_min:
            return s, k + 1
    return s, n
