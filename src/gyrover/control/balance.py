"""Balance control, paper Sec. 4 (Proposition 1) and Sec. 7.1 (modified u6).

Plant: the torque model of eq. (1). The law computes the accelerations ``u5 =
alpha_ddot`` and ``u6 = gamma_ddot`` of the reduced model eq. (6) and realises them with
the computed-torque transform of eqs. (3)-(5) (:func:`gyrover.model.computed_torque_k`).

With ``e = beta - pi/2`` and ``beta_ddot`` from eq. (6) (computed from the state, not
measured), the third derivative of the lean is (eq. 7, corrected)::

    beta''' = h1 beta_dot + h2 u5 + h3 u6
    h1 = G_m sin b - I_m cos 2b ad^2 - J_m cos b ad gd     (paper omits the last term)
    h2 = -I_m sin 2b ad - J_m sin b gd
    h3 = -J_m sin b ad                                    (paper prints ad^2)

Law (eq. 8 and the Sec. 7.1 form of eq. 9; ``k1 = 1`` is eq. 9 exactly)::

    u5 = -(ad - s0 (k2 V)^(1/4)),   s0 = +1 if alpha_dot(0) > 0 else -1
    u6 = -((2+k1) e + (3+2k1) e' + (2+k1) e'' + h1 e' + h2 u5) / h3
    V  = e^2/2 + (e' + e)^2/2 + (e'' + (1+k1)(e' + e))^2/2          (eq. 10 / V* of Sec. 7.1)

so that ``e''' = -((2+k1) e + (3+2k1) e' + (2+k1) e'')``, characteristic polynomial
``(s+1)(s^2 + (1+k1) s + 2 + k1)``.

Singularities. ``h3 = 0`` when ``alpha_dot = 0`` or ``sin(beta) = 0``: the division uses
``h3`` replaced by ``+-h3_min`` (sign of h3, + at 0) whenever ``|h3| < h3_min``, so the
command stays finite (and large). ``sin(beta) -> 0`` is a fall, which the simulator
detects before it happens (``beta_min``).
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .._jit import kernel, where
from ..layout import field_index
from ..model import (
    SAD,
    SB,
    SBD,
    SGD,
    UA,
    UG,
    computed_torque_s_k,
    lean_acceleration_sc_k,
    reduced_coefficients_k,
    reduced_coefficients_s_k,
    sincos_k,
)
from ..params import P_G, P_IX, P_IZ, P_M, P_R
from .base import Controller

__all__ = [
    "BalanceGains",
    "lean_jerk_coefficients",
    "lyapunov_v",
    "balance_accelerations",
    "sigma",
    "in_domain_D",
    "steady_turn_gamma_dot",
    "closed_form_lean_error",
    "PAPER",
]


class BalanceGains(BaseModel):
    """Gains of Prop. 1 / Sec. 7.1."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    k1: float = Field(1.0, gt=0, allow_inf_nan=False, description="Sec. 7.1 gain (1 = Prop. 1)")
    k2: float = Field(1.0, gt=0, allow_inf_nan=False, description="eq. (8) gain on V^(1/4)")
    h3_min: float = Field(1e-6, gt=0, allow_inf_nan=False, description="guard on |h3|")


G = field_index(BalanceGains)
G_K1, G_K2, G_H3_MIN = G["k1"], G["k2"], G["h3_min"]
#: Memory: s0 of eq. (8), the sign of alpha_dot(0).
C_S0 = 0


@kernel
def lean_jerk_coefficients_sc_k(Gm, Im, Jm, sb, cb, ad, gd):
    """(h1, h2, h3) of eq. (7) from the reduced coefficients and sb, cb."""
    h1 = Gm * sb - Im * (cb * cb - sb * sb) * ad * ad - Jm * cb * ad * gd
    h2 = -Im * 2.0 * sb * cb * ad - Jm * sb * gd
    h3 = -Jm * sb * ad
    return h1, h2, h3


@kernel
def lean_jerk_coefficients_k(p, beta, ad, gd):
    """(h1, h2, h3) of eq. (7), corrected."""
    Gm, Im, Jm = reduced_coefficients_k(p)
    sb, cb = sincos_k(beta)
    return lean_jerk_coefficients_sc_k(Gm, Im, Jm, sb, cb, ad, gd)


@kernel
def lyapunov_v_k(k1, e, ed, edd):
    """V of eq. (10) (k1 = 1) / V* of Sec. 7.1."""
    z2 = ed + e
    z3 = edd + (1.0 + k1) * z2
    return 0.5 * (e * e + z2 * z2 + z3 * z3)


@kernel
def balance_accelerations_sc_k(pc, s, sb, cb, k1, k2, s0, h3_min):
    """:func:`balance_accelerations_k` with sb = sin(beta), cb = cos(beta) given."""
    return balance_accelerations_s_k(pc[P_M], pc[P_R], pc[P_IX], pc[P_IZ], pc[P_G], s[SB], sb,
                                     cb, s[SAD], s[SBD], s[SGD], k1, k2, s0, h3_min)


@kernel
def balance_accelerations_s_k(m, R, Ix, Iz, g, beta, sb, cb, ad, bd, gd, k1, k2, s0, h3_min):
    """(u5, u6) of Prop. 1 from scalar parameters and state (sb, cb of beta given)."""
    Gm, Im, Jm = reduced_coefficients_s_k(m, R, Ix, Iz, g)
    e = beta - 0.5 * np.pi
    edd = lean_acceleration_sc_k(Gm, Im, Jm, sb, cb, ad, gd)
    V = lyapunov_v_k(k1, e, bd, edd)
    u5 = -(ad - s0 * np.sqrt(np.sqrt(k2 * V)))
    h1, h2, h3 = lean_jerk_coefficients_sc_k(Gm, Im, Jm, sb, cb, ad, gd)
    h3s = where(np.abs(h3) < h3_min, where(h3 >= 0.0, h3_min, -h3_min), h3)
    num = (2.0 + k1) * e + (3.0 + 2.0 * k1) * bd + (2.0 + k1) * edd + h1 * bd + h2 * u5
    return u5, -num / h3s


@kernel
def balance_accelerations_k(pc, s, k1, k2, s0, h3_min):
    """(u5, u6) of eqs. (8)-(9) / Sec. 7.1 at state s."""
    sb, cb = sincos_k(s[SB])
    return balance_accelerations_sc_k(pc, s, sb, cb, k1, k2, s0, h3_min)


@kernel
def balance_torques_s_k(m, R, Ix, Iz, g, beta, ad, bd, gd, k1, k2, s0, h3_min):
    """Torques (u1, u2) of Prop. 1 realised by eqs. (3)-(5), scalar form (the whole law)."""
    sb, cb = sincos_k(beta)
    u5, u6 = balance_accelerations_s_k(m, R, Ix, Iz, g, beta, sb, cb, ad, bd, gd, k1, k2, s0,
                                       h3_min)
    return computed_torque_s_k(m, R, Ix, Iz, g, sb, cb, ad, bd, gd, u5, u6)


@kernel
def _law(t, s, pc, g, ref, cs, u):
    u1, u2 = balance_torques_s_k(pc[P_M], pc[P_R], pc[P_IX], pc[P_IZ], pc[P_G], s[SB], s[SAD],
                                 s[SBD], s[SGD], g[G_K1], g[G_K2], cs[C_S0], g[G_H3_MIN])
    u[UA] = u1
    u[UG] = u2


@kernel
def _init(s, pc, g, ref, cs):
    cs[C_S0] = where(s[SAD] > 0.0, 1.0, -1.0)


PAPER = Controller(
    task="balance",
    name="paper",
    plant="torque",
    gains=BalanceGains,
    law=_law,
    init=_init,
    n_memory=1,
    describe="Prop. 1 (eqs. 8-9) with corrected h1..h3; Sec. 7.1 gain k1 (k1=1: Prop. 1)",
    lanes=True,
    # a hand-specialised lane block of its own (gyrover.engine.lanes.prop1_lanes_cover)
    extra={"lane_block": "prop1"},
)


# ----------------------------------------------------------------- analysis helpers
def lean_jerk_coefficients(params, beta, alpha_dot, gamma_dot) -> tuple:
    """(h1, h2, h3) of eq. (7), corrected, for arrays."""
    from ..model import phys_array

    return lean_jerk_coefficients_k(phys_array(params), np.asarray(beta), alpha_dot, gamma_dot)


def lyapunov_v(e, e_dot, e_ddot, k1: float = 1.0):
    """V of eq. (10) (or V* of Sec. 7.1 for k1 != 1)."""
    return lyapunov_v_k(k1, np.asarray(e), np.asarray(e_dot), np.asarray(e_ddot))


def balance_accelerations(params, s: np.ndarray, gains: BalanceGains | None = None):
    """(u5, u6) of Prop. 1 for states of shape (..., 8); s0 from the sign of alpha_dot."""
    from ..model import phys_array

    gains = gains or BalanceGains()
    sc = np.moveaxis(np.asarray(s, dtype=float), -1, 0)
    s0 = np.where(sc[SAD] > 0, 1.0, -1.0)
    return balance_accelerations_k(phys_array(params), sc, gains.k1, gains.k2, s0, gains.h3_min)


def _out(x: np.ndarray):
    return float(x) if x.ndim == 0 else x


def sigma(a, b, c):
    """sigma of Sec. 4 for a = beta(0) - pi/2, b = beta_dot(0), c = beta_ddot(0) (arrays)."""
    a, b, c = (np.asarray(x, dtype=float) for x in (a, b, c))
    return _out(np.abs(3 * a + 2 * b + c) / 2 + np.abs(a + 2 * b + c) / 2
                + np.abs(a + b) / math.sqrt(2))


def in_domain_D(params, beta0, alpha_dot0, beta_dot0, gamma_dot0):
    """(sigma, inside) for the domain D of Prop. 1 (alpha_dot(0) != 0, 0<beta<pi, sigma<pi/2).

    beta_ddot(0) is the one the state gives (eq. 6). Arrays broadcast; ``params`` is a
    :class:`~gyrover.Params`, a (5,) array or an (N, 5) array of rows. Scalars in give
    ``(float, bool)``.
    """
    from ..model import lean_acceleration_k, phys_array

    b0, ad, bd, gd = (np.asarray(x, dtype=float) for x in (beta0, alpha_dot0, beta_dot0,
                                                           gamma_dot0))
    with np.errstate(all="ignore"):
        c = lean_acceleration_k(phys_array(params), b0, ad, gd)
    sg = np.asarray(sigma(b0 - math.pi / 2, bd, c))
    inside = (ad != 0.0) & (b0 > 0.0) & (b0 < math.pi) & (sg < math.pi / 2)
    return (float(sg), bool(inside)) if inside.ndim == 0 else (sg, inside)


def steady_turn_gamma_dot(params, beta0, alpha_dot0):
    """The rolling rate that makes beta_ddot(0) = 0 (eq. 15 with beta_ddot = 0): a steady turn.

    Arrays broadcast (``params`` as in :func:`in_domain_D`) and give NaN where no such rate
    exists (``alpha_dot0 == 0`` off upright); a scalar call raises ``ValueError`` there.
    """
    from ..model import phys_array, reduced_coefficients_k, sincos_k

    Gm, Im, Jm = reduced_coefficients_k(phys_array(params))
    b, ad = np.asarray(beta0, dtype=float), np.asarray(alpha_dot0, dtype=float)
    sb, cb = sincos_k(b)
    with np.errstate(all="ignore"):
        gd = -(Gm * cb + Im * cb * sb * ad * ad) / (Jm * sb * ad)
    gd = np.where(ad == 0.0, np.where(np.abs(cb) < 1e-15, 0.0, np.nan), gd)
    if gd.ndim == 0 and np.isnan(gd):
        raise ValueError("no steady turn with alpha_dot0 = 0 unless beta0 = pi/2")
    return _out(gd)


def closed_form_lean_error(t, a: float, b: float, c: float, k1: float = 1.0):
    """Closed-form e(t) = beta(t) - pi/2 of e''' = -((2+k1)e + (3+2k1)e' + (2+k1)e'').

    For k1 = 1 this is the solution printed in Sec. 4 (with the /2 applying to the whole
    bracket): ``e^-t ((3a+2b+c) + sqrt2 (a+b) sin(sqrt2 t) - (a+2b+c) cos(sqrt2 t)) / 2``.
    General k1: roots -1 and the pair of s^2 + (1+k1) s + (2+k1).
    """
    t = np.asarray(t, dtype=float)
    if k1 == 1.0:
        r2 = math.sqrt(2.0)
        return np.exp(-t) * (
            (3 * a + 2 * b + c) + r2 * (a + b) * np.sin(r2 * t) - (a + 2 * b + c) * np.cos(r2 * t)
        ) / 2
    coeffs = [1.0, 2.0 + k1, 3.0 + 2.0 * k1, 2.0 + k1]
    roots = np.roots(coeffs)
    V = np.vander(roots, 3, increasing=True).T  # rows: 1, r, r^2
    w = np.linalg.solve(V.astype(complex), np.array([a, b, c], dtype=complex))
    return np.real(np.exp(np.outer(t, roots)) @ w).reshape(t.shape)
