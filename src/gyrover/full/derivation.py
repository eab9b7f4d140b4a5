"""The full Gyrover derived with Kane's method: wheel, internal mechanism, tilting flywheel.

Reads like sympy's rolling-disc example (``sympy.physics.mechanics``, "A rolling disc,
with Kane's method"), extended by the two bodies the paper's Sec. 3 leaves out.

Frames and coordinates (the disk's, :mod:`gyrover.derivation`, plus three):

* N inertial (Z up); A = N rotated by ``alpha`` about N.z (heading; A.x is the rolling
  direction); L = A rotated by ``pi/2 - beta`` about A.x (lean frame: L.y is the axle,
  beta the angle from Z to it, upright at pi/2; L.z points from the contact to the
  wheel centre C); D = L rotated by ``gamma`` about L.y (the wheel).
* I = L rotated by ``theta`` about L.y: the internal mechanism, a pendulum hung from the
  axle, its centre at ``C - l_i I.z`` (below the axle when theta = 0 and upright). The
  drive motor acts between I and D: ``tau_d L.y`` on D, ``-tau_d L.y`` on I.
* G = I rotated by ``beta_a`` about I.x: the gimbal. Its axis I.x is fixed in the
  mechanism, perpendicular to the axle (I.y) and to the pendulum arm (I.z); beta_a = 0
  means the flywheel axis G.y is coaxial with the axle. The gimbal is massless; the
  tilt motor acts between I and G: ``tau_t I.x`` on G, ``-tau_t I.x`` on I.
* F = G rotated by ``gamma_a`` about G.y: the flywheel, its centre at ``C - l_f I.z``
  (the gimbal axis passes through it). The spin motor acts between G and F:
  ``tau_s G.y`` on F, ``-tau_s G.y`` on G.

Generalised speeds: the coordinate rates ``u = (alpha_dot, beta_dot, gamma_dot,
theta_dot, beta_a_dot, gamma_a_dot)``; gamma_a_dot is the flywheel's spin relative to
the gimbal. The flywheel's axial momentum is ``h = Iz_f (omega_F . G.y)``, the absolute
axial spin rate times Iz_f, positive when it spins like a forward-rolling wheel.

Rolling without slip: the wheel's material contact point P has zero velocity, so
``v_C = omega_D x (R L.z)`` (the nonholonomic constraints, as in the disk derivation);
the contact point on the ground moves with ``R gamma_dot (cos alpha, sin alpha)``.

Loads: gravity on the three centres; the three motor torques; an optional yaw friction
torque at the contact, ``-c_yaw (omega_D . N.z) N.z`` on the wheel (a pivoting
resistance, for the Kelvin-Tait-Chetaev check).

Inertias about each body's centre: wheel ``diag(Ix_w, Iz_w, Ix_w)`` in L, mechanism
``diag(Ix_i, Iz_i, Ix_i)`` in I, flywheel ``diag(Ix_f, Iz_f, Ix_f)`` in G.

Outputs besides ``M(q) u_dot = F(q, u, tau)``: the contact force on the wheel (from the
momentum balance of the whole robot, ``F_c = sum m_k a_k + m g N.z``), affine in
u_dot, in heading-frame components (A.x longitudinal, A.y lateral, N.z normal); the
energy ``T + U`` (zero potential with every centre at ground level).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import sympy as sp
import sympy.physics.mechanics as me

__all__ = ["FullDerivation", "derive", "PARAM_SYMBOLS", "PARAM_INDEX", "Q_NAMES", "U_NAMES",
           "TAU_NAMES"]

# the names live in a module without sympy (the kernels and every run read them)
from .names import PARAM_INDEX, PARAM_SYMBOLS, Q_NAMES, TAU_NAMES, U_NAMES  # noqa: E402


@dataclass(frozen=True)
class FullDerivation:
    """Result of :func:`derive`, all in plain symbols (names as in the tuples above)."""

    q: tuple
    u: tuple
    params: tuple
    tau: tuple
    mass_matrix: sp.Matrix  #: M(q), 6x6
    forcing: sp.Matrix  #: F(q, u, tau), 6x1
    contact_A: sp.Matrix  #: (3, 6): contact force = contact_A u_dot + contact_b
    contact_b: sp.Matrix  #: (3, 1)
    energy: sp.Expr  #: T + U
    h: sp.Expr  #: flywheel axial momentum Iz_f (omega_F . G.y)


@lru_cache(maxsize=1)
def derive() -> FullDerivation:
    """Kane's equations of the full robot (about 4 s; cached per process)."""
    t = me.dynamicsymbols._t
    alpha, beta, gamma, theta, beta_a, gamma_a = me.dynamicsymbols(" ".join(Q_NAMES))
    u = me.dynamicsymbols("u1:7")
    u1, u2, u3, u4, u5, u6 = u
    (m_w, R, Ix_w, Iz_w, m_i, l_i, Ix_i, Iz_i,
     m_f, l_f, Ix_f, Iz_f, g, c_yaw) = sp.symbols(" ".join(PARAM_SYMBOLS), real=True)
    tau_d, tau_t, tau_s = sp.symbols(" ".join(TAU_NAMES), real=True)

    # Frames: heading, lean, wheel, mechanism, gimbal, flywheel.
    N = me.ReferenceFrame("N")
    A = N.orientnew("A", "Axis", [alpha, N.z])
    L = A.orientnew("L", "Axis", [sp.pi / 2 - beta, A.x])
    D = L.orientnew("D", "Axis", [gamma, L.y])
    I = L.orientnew("I", "Axis", [theta, L.y])  # noqa: E741  (the paper's mechanism frame)
    G = I.orientnew("G", "Axis", [beta_a, I.x])
    F = G.orientnew("F", "Axis", [gamma_a, G.y])
    w_L = u1 * N.z - u2 * A.x
    L.set_ang_vel(N, w_L)
    D.set_ang_vel(N, w_L + u3 * L.y)
    I.set_ang_vel(N, w_L + u4 * L.y)
    G.set_ang_vel(N, w_L + u4 * L.y + u5 * I.x)
    F.set_ang_vel(N, w_L + u4 * L.y + u5 * I.x + u6 * G.y)

    # Points: the material contact point (no slip), the centres.
    O = me.Point("O")
    P = O.locatenew("P", 0)
    P.set_vel(N, 0)
    C = P.locatenew("C", R * L.z)
    C.v2pt_theory(P, N, D)
    Ci = C.locatenew("Ci", -l_i * I.z)
    Ci.v2pt_theory(C, N, I)
    Cf = C.locatenew("Cf", -l_f * I.z)
    Cf.v2pt_theory(C, N, I)

    wheel = me.RigidBody("wheel", C, D, m_w, (me.inertia(L, Ix_w, Iz_w, Ix_w), C))
    mech = me.RigidBody("mech", Ci, I, m_i, (me.inertia(I, Ix_i, Iz_i, Ix_i), Ci))
    fly = me.RigidBody("fly", Cf, F, m_f, (me.inertia(G, Ix_f, Iz_f, Ix_f), Cf))
    yaw_rate = D.ang_vel_in(N).dot(N.z)
    loads = [
        (C, -m_w * g * N.z), (Ci, -m_i * g * N.z), (Cf, -m_f * g * N.z),
        (D, tau_d * L.y - c_yaw * yaw_rate * N.z), (I, -tau_d * L.y - tau_t * I.x),
        (G, tau_t * I.x - tau_s * G.y), (F, tau_s * G.y),
    ]
    qs = [alpha, beta, gamma, theta, beta_a, gamma_a]
    kane = me.KanesMethod(N, q_ind=qs, u_ind=list(u),
                          kd_eqs=[qi.diff(t) - ui for qi, ui in zip(qs, u, strict=True)])
    kane.kanes_equations([wheel, mech, fly], loads)

    # Contact force on the wheel from the whole robot's momentum balance.
    ud = [ui.diff(t) for ui in u]
    qd_to_u = {qi.diff(t): ui for qi, ui in zip(qs, u, strict=True)}
    total = sp.zeros(3, 1)
    for pt, mass in ((C, m_w), (Ci, m_i), (Cf, m_f)):
        acc = pt.acc(N).subs(qd_to_u)
        total += mass * acc.to_matrix(A)
    total += (m_w + m_i + m_f) * g * N.z.to_matrix(A)
    cA = total.jacobian(ud)
    cb = total.subs({x: 0 for x in ud})

    KE = sum(b.kinetic_energy(N) for b in (wheel, mech, fly))
    U = sum(mass * g * pt.pos_from(P).dot(N.z) for pt, mass in ((C, m_w), (Ci, m_i), (Cf, m_f)))
    h = Iz_f * F.ang_vel_in(N).dot(G.y)

    qp = sp.symbols(" ".join(Q_NAMES), real=True)
    up = sp.symbols(" ".join(U_NAMES), real=True)
    rep = dict(zip(u, up, strict=True))
    rep_q = dict(zip(qs, qp, strict=True))

    def plain(e):
        return e.subs(qd_to_u).subs(rep).subs(rep_q)

    return FullDerivation(
        q=qp, u=up, params=(m_w, R, Ix_w, Iz_w, m_i, l_i, Ix_i, Iz_i, m_f, l_f, Ix_f, Iz_f, g,
                            c_yaw),
        tau=(tau_d, tau_t, tau_s),
        mass_matrix=plain(kane.mass_matrix), forcing=plain(kane.forcing),
        contact_A=plain(cA), contact_b=plain(cb), energy=plain(KE + U), h=plain(h),
    )
