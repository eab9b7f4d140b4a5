"""Generators of docs/controllers.md: the linearised line loop and the balance measurements."""

from __future__ import annotations

import numpy as np

from gyrover.params import Params

from ._common import table

#: The generators of this module, by function name.
GENERATED: tuple[str, ...] = ("eigenvalues",)


def _line_jacobian(v: float, P: Params, wn=7.0, zeta=1.0, kh=2.0, D=0.6) -> np.ndarray:
    """Jacobian at the origin of the improved line loop, straight line at speed v.

    x = (cross-track y, heading error psi, lean delta, lean rate): LOS guidance with its
    feed-forward, the steady-turn lean reference J_m U w_g / G_m, the lean inversion of
    eq. (6); by central differences (the map is linear, so they are exact up to rounding).
    """
    Gm, Jm, R = P.Gm, P.Jm, P.R
    kp, kd, U = wn * wn, 2 * zeta * wn, v / R

    def f(x):
        y, psi, d, dd = x
        wg = kh * (-y / D - psi) - v * psi / D
        dr = Jm * U * wg / Gm
        ua = (Gm * d + kp * (d - dr) + kd * dd) / (Jm * U)
        return np.array([v * psi, ua, dd, -kp * (d - dr) - kd * dd])

    h = 1e-6
    return np.column_stack([(f(h * e) - f(-h * e)) / (2 * h) for e in np.eye(4)])


def _fmt_eigs(ev: np.ndarray) -> str:
    out, skip = [], False
    ev = np.sort_complex(np.round(ev, 6))
    for i, z in enumerate(ev):
        if skip:
            skip = False
            continue
        if abs(z.imag) > 1e-6:
            out.append(f"{z.real:.2f} ± {abs(z.imag):.2f}i")
            skip = i + 1 < len(ev) and abs(ev[i + 1] - np.conj(z)) < 1e-6
        else:
            out.append(f"{z.real:.2f}")
    return ", ".join(out)


def eigenvalues() -> str:
    """The closed-loop eigenvalues of the linearised improved line loop at 0.4-1 m/s."""
    P = Params()
    rows = [[f"{v:.1f} m/s", _fmt_eigs(np.linalg.eigvals(_line_jacobian(v, P)))]
            for v in (0.4, 0.7, 1.0)]
    return "\n".join("   " + ln for ln in table(["v", "eigenvalues (1/s)"], rows).splitlines())
