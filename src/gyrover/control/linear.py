"""Linearisation of the Gyrover about its steady motions (the numbers; python-control's
``StateSpace`` is built by :func:`gyrover.interop.linearize.linearize`).

Specification
-------------
A *steady motion* of the free disk of eq. (1) is a motion with ``beta``, ``alpha_dot``,
``gamma_dot`` constant, ``beta_dot = 0`` and zero torques (u1 = u2 = 0). With
``beta_dot = 0`` the rows alpha and gamma of eq. (1) have N1 = N3 = 0, so the rates stay
constant; the beta row asks for the steady-turn relation (eq. 15 with beta_ddot = 0)::

    G_m cos b + I_m cos b sin b ad^2 + J_m sin b ad gd = 0

(straight rolling, ad = 0: b = pi/2 with any gd). The heading alpha and the rolling
angle gamma are cyclic (they do not enter M or N), so deviations from the nominal
``alpha0 + ad t``, ``gamma0 + gd t`` obey time-invariant linear equations; the contact
point (x, y) does not in a turn, and is left out.

States (``states="reduced"``, the default): ``beta, alpha_dot, beta_dot, gamma_dot``;
``states="angles"`` adds ``alpha`` and ``gamma`` (deviations from their nominal ramps):
``alpha, beta, gamma, alpha_dot, beta_dot, gamma_dot``. Inputs: ``u1, u2`` [N m]
(torque model, eq. 1) or, with ``plant="velocity"``, ``u_alpha, u_gamma`` [rad/s]
(eq. 18, whose state is ``beta, beta_dot`` plus ``alpha, gamma`` with ``"angles"``).
Outputs: the states (C = I, D = 0), named like them.

The Jacobians come from the independent Kane derivation (:mod:`gyrover.derivation`):
with ``q_ddot = M^-1 F`` (F = N + B tau), ``d q_ddot / dz = M^-1 (dF/dz - dM/dz q_ddot)``,
where ``dF/dz`` and ``dM/dbeta`` are differentiated symbolically once and evaluated
numerically, as fixed sequences of IEEE operations (:mod:`gyrover.numerics`): the same
bits on every CPU. Tests check them against finite differences of the simulator's kernels.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..elementary import sincos_k
from ..errors import SteadyMotionError
from ..numerics.lambdify import lambdify_fixed
from ..numerics.linalg import matmul, solve
from ..params import Params

__all__ = ["linear_model", "jacobians", "steady_beta", "SteadyMotionError", "REDUCED_STATES",
           "ANGLE_STATES", "TORQUE_INPUTS", "VELOCITY_INPUTS"]

REDUCED_STATES: tuple[str, ...] = ("beta", "alpha_dot", "beta_dot", "gamma_dot")
ANGLE_STATES: tuple[str, ...] = ("alpha", "beta", "gamma", "alpha_dot", "beta_dot", "gamma_dot")
TORQUE_INPUTS: tuple[str, ...] = ("u1", "u2")
VELOCITY_INPUTS: tuple[str, ...] = ("u_alpha", "u_gamma")
#: Relative tolerance on beta_ddot at the operating point (a steady motion has 0).
STEADY_RTOL = 1e-9


@lru_cache(maxsize=1)
def _jacobian_functions() -> dict:
    """Symbolic dM/dbeta and dF/dz (z = beta, ad, bd, gd, tau1, tau2), lambdified."""
    from ..derivation import derive

    d = derive()
    a, b, _ = d.q
    ad, bd, gd = d.qd
    t1, t2 = d.tau
    args = (*d.params, a, b, ad, bd, gd, t1, t2)
    zs = (b, ad, bd, gd, t1, t2)
    M, F = d.mass_matrix, d.forcing
    return {
        "M": lambdify_fixed(args, M),
        "F": lambdify_fixed(args, F),
        "dM_db": lambdify_fixed(args, M.diff(b)),
        "dF": [lambdify_fixed(args, F.diff(z)) for z in zs],
    }


def _num(x: object, name: str) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating):
        raise SteadyMotionError(f"{name} must be a number, got {x!r}")
    v = float(x)
    if not math.isfinite(v):
        raise SteadyMotionError(f"{name} must be finite, got {v!r}")
    return v


def _beta_residual(p: Params, beta: float, ad: float, gd: float) -> float:
    sb, cb = (float(v) for v in sincos_k(np.asarray(beta, dtype=float)))
    return -(p.Gm * cb + p.Im * cb * sb * ad * ad + p.Jm * sb * ad * gd)


def steady_beta(params: Params, alpha_dot: float, gamma_dot: float) -> float:
    """The lean beta of the steady motion with rates (alpha_dot, gamma_dot), nearest pi/2.

    Solves the steady-turn relation (eq. 15 with beta_ddot = 0) for beta in (0, pi).

    Raises
    ------
    SteadyMotionError
        If no beta in (0, pi) makes the motion steady.
    """
    from scipy.optimize import brentq

    ad, gd = _num(alpha_dot, "alpha_dot"), _num(gamma_dot, "gamma_dot")
    if ad == 0.0:
        return math.pi / 2
    grid = np.linspace(1e-6, math.pi - 1e-6, 4001)
    f = np.array([_beta_residual(params, b, ad, gd) for b in grid])
    idx = np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) <= 0)
    if idx.size == 0:
        raise SteadyMotionError(
            f"no steady turn with alpha_dot = {ad!r} and gamma_dot = {gd!r} rad/s")
    roots = [brentq(lambda b: _beta_residual(params, b, ad, gd), grid[i], grid[i + 1],
                    xtol=1e-15, rtol=4 * np.finfo(float).eps) for i in idx]
    return float(min(roots, key=lambda b: abs(b - math.pi / 2)))


def _operating_point(p: Params, beta, alpha_dot, gamma_dot) -> tuple[float, float, float]:
    from ..control.balance import steady_turn_gamma_dot

    ad = 0.0 if alpha_dot is None else _num(alpha_dot, "alpha_dot")
    if beta is None:
        if gamma_dot is None:
            raise SteadyMotionError("give gamma_dot (or beta) to fix the steady motion")
        b = steady_beta(p, ad, gamma_dot)
    else:
        b = _num(beta, "beta")
    if not 0.0 < b < math.pi:
        raise SteadyMotionError(f"beta must lie in (0, pi), got {b!r}")
    if gamma_dot is None:
        try:
            gd = steady_turn_gamma_dot(p, b, ad)
        except ValueError as e:
            raise SteadyMotionError(str(e)) from None
    else:
        gd = _num(gamma_dot, "gamma_dot")
    res = _beta_residual(p, b, ad, gd)
    scale = p.Gm + p.Im * ad * ad + p.Jm * abs(ad * gd)
    if abs(res) > STEADY_RTOL * scale:
        hint = ""
        if ad != 0.0:
            hint = f"; the steady turn at this beta and alpha_dot has gamma_dot = " \
                   f"{steady_turn_gamma_dot(p, b, ad):.12g} rad/s"
        raise SteadyMotionError(
            f"not a steady motion: beta_ddot = {res:.3g} rad/s^2 at beta = {b!r}, "
            f"alpha_dot = {ad!r}, gamma_dot = {gd!r} (linearize about steady motions only"
            f"{hint})")
    return b, ad, gd


def jacobians(params: Params, beta: float, alpha_dot: float, gamma_dot: float,
              beta_dot: float = 0.0, u1: float = 0.0, u2: float = 0.0) -> tuple:
    """Jacobians of ``q_ddot`` of eq. (1) from the Kane derivation at one state.

    Returns
    -------
    (J, qdd) : (ndarray (3, 6), ndarray (3,))
        ``J[i, j] = d q_ddot_i / d z_j`` with z = (beta, alpha_dot, beta_dot, gamma_dot,
        u1, u2), and the accelerations ``q_ddot = (alpha_ddot, beta_ddot, gamma_ddot)``.
    """
    f = _jacobian_functions()
    args = (*params.as_array(), 0.0, beta, alpha_dot, beta_dot, gamma_dot, u1, u2)
    M = np.array(f["M"](*args), dtype=float)
    F = np.array(f["F"](*args), dtype=float).ravel()
    qdd = solve(M, F)
    dM = np.array(f["dM_db"](*args), dtype=float)
    cols = []
    for j, dfz in enumerate(f["dF"]):
        rhs = np.array(dfz(*args), dtype=float).ravel() * np.ones(3)  # constant 0 rows
        if j == 0:
            rhs = rhs - matmul(dM, qdd[:, None])[:, 0]
        cols.append(solve(M, rhs))
    return np.column_stack(cols), qdd


def _velocity_lean_jacobian(params: Params, beta: float, ad: float, gd: float) -> np.ndarray:
    """d beta_ddot / d(beta, u_alpha, u_gamma) of eq. (18), from the derivation's beta row."""
    f = _jacobian_functions()
    args = (*params.as_array(), 0.0, beta, ad, 0.0, gd, 0.0, 0.0)
    M = np.array(f["M"](*args), dtype=float)
    dM = np.array(f["dM_db"](*args), dtype=float)
    F1 = float(np.ravel(f["F"](*args))[1])
    dF = [float((np.ravel(f["dF"][j](*args)) * np.ones(3))[1]) for j in (0, 1, 3)]
    # beta row of eq. (1): M22 beta_ddot = F_2 (M21 = M23 = 0, so alpha/gamma accelerations
    # do not enter it: eq. 18 holds whatever the rate servos do)
    b_dd = F1 / M[1, 1]
    return np.array([(dF[0] - dM[1, 1] * b_dd) / M[1, 1], dF[1] / M[1, 1], dF[2] / M[1, 1]])


def linear_model(params: Params | None = None, *, beta: float | None = None,
                 alpha_dot: float | None = 0.0, gamma_dot: float | None = None,
                 plant: str = "torque", states: str = "reduced") -> tuple:
    """A, B of the linearisation about a steady motion (see :mod:`gyrover.interop.linearize`).

    Returns
    -------
    (A, B, state_names, input_names, operating_point)
    """
    if plant not in ("torque", "velocity"):
        raise ValueError(f"unknown plant {plant!r} (torque or velocity)")
    if states not in ("reduced", "angles"):
        raise ValueError(f"unknown state set {states!r} (reduced or angles)")
    p = params or Params()
    b, ad, gd = _operating_point(p, beta, alpha_dot, gamma_dot)
    if plant == "torque":
        J, _ = jacobians(p, b, ad, gd)
        # z = (beta, ad, bd, gd, u1, u2); q_ddot rows (alpha, beta, gamma)
        names = ANGLE_STATES if states == "angles" else REDUCED_STATES
        ix = {n: i for i, n in enumerate(names)}
        n = len(names)
        A, B = np.zeros((n, n)), np.zeros((n, 2))
        A[ix["beta"], ix["beta_dot"]] = 1.0
        if states == "angles":
            A[ix["alpha"], ix["alpha_dot"]] = 1.0
            A[ix["gamma"], ix["gamma_dot"]] = 1.0
        zcols = {"beta": 0, "alpha_dot": 1, "beta_dot": 2, "gamma_dot": 3}
        for row, acc in (("alpha_dot", 0), ("beta_dot", 1), ("gamma_dot", 2)):
            for col, j in zcols.items():
                A[ix[row], ix[col]] = J[acc, j]
            B[ix[row]] = J[acc, 4:6]
        inputs = TORQUE_INPUTS
    else:
        jb = _velocity_lean_jacobian(p, b, ad, gd)
        names = ("alpha", "beta", "gamma", "beta_dot") if states == "angles" \
            else ("beta", "beta_dot")
        ix = {nm: i for i, nm in enumerate(names)}
        n = len(names)
        A, B = np.zeros((n, n)), np.zeros((n, 2))
        A[ix["beta"], ix["beta_dot"]] = 1.0
        A[ix["beta_dot"], ix["beta"]] = jb[0]
        B[ix["beta_dot"]] = jb[1:]
        if states == "angles":
            B[ix["alpha"], 0] = 1.0
            B[ix["gamma"], 1] = 1.0
        inputs = VELOCITY_INPUTS
    return A, B, tuple(names), tuple(inputs), {"beta": b, "alpha_dot": ad, "gamma_dot": gd}
