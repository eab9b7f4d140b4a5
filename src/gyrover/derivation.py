"""Independent symbolic derivation of the rolling-disk equations (Kane's method).

This module re-derives eq. (1) and eq. (2) from first principles with
``sympy.physics.mechanics``, so that the numeric model in :mod:`gyrover.model` can be
checked against it rather than against the paper's print.

Construction (``shared/paper/conventions.md``):

* inertial frame N (X, Y on the ground, Z up);
* heading frame A: N rotated by alpha about N.z; A.x is the rolling direction;
* lean frame L: A rotated by (pi/2 - beta) about A.x; L.y is the spin axis, so beta is
  the angle from Z to the axis; L.z points from the contact point to the centre;
* disk frame D: L rotated by gamma about L.y;
* rolling without slip: the material contact point has zero velocity, so the centre
  moves with ``omega_D x (R L.z)``;
* generalised speeds u1, u2, u3 = alpha_dot, beta_dot, gamma_dot; central inertia
  ``diag(Ix, Iz, Ix)`` in L;
* loads: gravity on the centre, a steering torque ``tau1 N.z`` on the lean frame, and a
  drive torque ``tau2 L.y`` between the lean frame and the disk.

Kane's equations give ``M(q) u_dot = F(q, u, tau)``; with ``tau = 0`` the forcing F is
the paper's N(q, qd), and ``dF/dtau`` is its B.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import sympy as sp
import sympy.physics.mechanics as me

__all__ = ["Derivation", "derive", "numeric_functions"]


@dataclass(frozen=True)
class Derivation:
    """Result of :func:`derive` (all sympy expressions in plain symbols)."""

    q: tuple  #: (alpha, beta, gamma)
    qd: tuple  #: (alpha_dot, beta_dot, gamma_dot)
    params: tuple  #: (m, R, Ix, Iz, g)
    tau: tuple  #: (tau1, tau2)
    mass_matrix: sp.Matrix  #: M(q), 3x3
    forcing: sp.Matrix  #: N(q, qd) + B tau, 3x1
    centre_velocity: sp.Matrix  #: (X_dot, Y_dot, Z_dot) of the centre
    contact_from_centre: sp.Matrix  #: (x_a - X, y_a - Y): the contact point relative to the centre


@lru_cache(maxsize=1)
def derive() -> Derivation:
    """Derive M, N, B and the centre velocity with Kane's method (about 3 s)."""
    alpha, beta, gamma = me.dynamicsymbols("alpha beta gamma")
    u1, u2, u3 = me.dynamicsymbols("u1:4")
    m, R, Ix, Iz, g = sp.symbols("m R I_x I_z g", positive=True)
    tau1, tau2 = sp.symbols("tau1 tau2")

    N = me.ReferenceFrame("N")
    A = N.orientnew("A", "Axis", [alpha, N.z])
    L = A.orientnew("L", "Axis", [sp.pi / 2 - beta, A.x])
    D = L.orientnew("D", "Axis", [gamma, L.y])
    L.set_ang_vel(N, u1 * N.z - u2 * A.x)
    D.set_ang_vel(N, u1 * N.z - u2 * A.x + u3 * L.y)

    O = me.Point("O")
    P = O.locatenew("P", 0)  # material point of the disk in contact: no slip
    P.set_vel(N, 0)
    C = P.locatenew("C", R * L.z)
    C.v2pt_theory(P, N, D)

    disk = me.RigidBody("disk", C, D, m, (me.inertia(L, Ix, Iz, Ix), C))
    loads = [(C, -m * g * N.z), (L, tau1 * N.z), (D, tau2 * L.y), (L, -tau2 * L.y)]
    t = me.dynamicsymbols._t
    kane = me.KanesMethod(
        N,
        q_ind=[alpha, beta, gamma],
        u_ind=[u1, u2, u3],
        kd_eqs=[alpha.diff(t) - u1, beta.diff(t) - u2, gamma.diff(t) - u3],
    )
    kane.kanes_equations([disk], loads)

    a, b, c = sp.symbols("alpha beta gamma")
    ad, bd, gd = sp.symbols("alpha_dot beta_dot gamma_dot")
    plain = {u1: ad, u2: bd, u3: gd}
    plain_q = {alpha: a, beta: b, gamma: c}

    def to_plain(expr):
        return sp.simplify(expr.subs(plain).subs(plain_q))

    vC = C.vel(N).express(N).to_matrix(N)
    rPC = (-R * L.z).express(N).to_matrix(N)[:2, :]
    return Derivation(
        q=(a, b, c),
        qd=(ad, bd, gd),
        params=(m, R, Ix, Iz, g),
        tau=(tau1, tau2),
        mass_matrix=to_plain(kane.mass_matrix),
        forcing=to_plain(kane.forcing),
        centre_velocity=to_plain(vC),
        contact_from_centre=to_plain(rPC),
    )


@lru_cache(maxsize=1)
def numeric_functions() -> dict:
    """Lambdified derivation: ``M(m,R,Ix,Iz,g,a,b,c)``, ``F(..., ad,bd,gd, tau1,tau2)``,
    ``vC(...)`` and ``contact(...)``, each vectorised over numpy arrays."""
    d = derive()
    args_q = (*d.params, *d.q)
    args = (*args_q, *d.qd, *d.tau)
    return {
        "M": sp.lambdify(args_q, d.mass_matrix, "numpy"),
        "F": sp.lambdify(args, d.forcing, "numpy"),
        "vC": sp.lambdify(args, d.centre_velocity, "numpy"),
        "contact": sp.lambdify(args_q, d.contact_from_centre, "numpy"),
    }


def evaluate(params: np.ndarray, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> tuple:
    """Evaluate the derivation at one state: returns (M (3,3), F (3,), vC (3,))."""
    f = numeric_functions()
    a = (*params, *q)
    M = np.array(f["M"](*a), dtype=float)
    F = np.array(f["F"](*a, *qd, *tau), dtype=float).ravel()
    v = np.array(f["vC"](*a, *qd, *tau), dtype=float).ravel()
    return M, F, v
