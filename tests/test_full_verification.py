"""Verification of the full robot's equations (issue 11): energy, reductions, the
gyroscopic stability thresholds, and Kelvin-Tait-Chetaev (dissipation)."""

from functools import cache

import numpy as np
import pytest
import sympy as sp
import sympy.physics.mechanics as me
from scipy.integrate import solve_ivp

from gyrover import derivation as disk_derivation
from gyrover.full.derivation import derive
from gyrover.full.linearize import linearize_full
from gyrover.full.model import accelerations, energy_state_k, rhs_compiled, state_from
from gyrover.full.params import FullParams

CENTRED = FullParams(l_i=0.0, l_f=0.0, tilt_locked=True)


def _h_crit(p: FullParams) -> float:
    return float(np.sqrt(p.m * p.g * p.R * p.A_prime))


def test_energy_conserved_passive_10s():
    # no inputs, no friction, every joint free; a rolling, leaning start with the
    # flywheel spinning and the mechanism and gimbal swinging
    p = FullParams()
    pv = p.vector()
    s0 = state_from(np.array([0.1, 1.4, 0.0, 0.3, 0.2, 0.0]),
                    np.array([0.5, 0.1, 12.0, 0.4, -0.3, 100.0]))
    zero = np.zeros(3)
    sol = solve_ivp(lambda t, y: rhs_compiled(pv, y, zero, False), (0, 10), s0,
                    method="DOP853", rtol=1e-12, atol=1e-12)
    assert sol.success
    e = np.array([float(energy_state_k(pv, y)) for y in sol.y.T])
    assert np.ptp(e) / abs(e[0]) < 1e-9
    assert np.ptp(sol.y[3]) > 0.1  # it really moved (lean), not a trivial rest


def test_reduces_to_disk_model_with_locked_light_bodies():
    # mechanism and flywheel locked to the lean frame (theta, beta_a, gamma_a rows and
    # columns dropped, their rates 0) and massless: exactly eq. (1) (gyrover.derivation)
    d = derive()
    sym = dict(zip((str(s) for s in d.params), d.params, strict=True))
    zero = {sym[k]: 0 for k in ("m_i", "l_i", "Ix_i", "Iz_i", "m_f", "l_f", "Ix_f", "Iz_f",
                                "c_yaw")}
    zero.update({d.u[i]: 0 for i in (3, 4, 5)})
    zero.update({d.q[3]: 0, d.q[4]: 0})
    zero[d.tau[1]] = zero[d.tau[2]] = 0
    M = d.mass_matrix[:3, :3].subs(zero)
    F = d.forcing[:3, :].subs(zero)
    dd = disk_derivation.derive()
    m, R, Ix, Iz, g = dd.params
    ren = {sym["m_w"]: m, sym["R"]: R, sym["Ix_w"]: Ix, sym["Iz_w"]: Iz, sym["g"]: g,
           **dict(zip(d.q[:3], dd.q, strict=True)), **dict(zip(d.u[:3], dd.qd, strict=True)),
           d.tau[0]: dd.tau[1]}
    M = M.xreplace(ren)
    F = F.xreplace(ren).subs(dd.tau[0], 0)
    assert sp.simplify(M - dd.mass_matrix) == sp.zeros(3, 3)
    assert sp.simplify(F - dd.forcing.subs(dd.tau[0], 0)) == sp.zeros(3, 1)


def test_reduction_numeric_against_gyrover_model():
    from gyrover.model import forward_dynamics
    from gyrover.params import Params

    rng = np.random.default_rng(4)
    for _ in range(10):
        pp = Params(m=rng.uniform(3, 9), R=rng.uniform(0.1, 0.3), Ix=rng.uniform(0.02, 0.1))
        # the disk as the wheel; massless, inertia-free mechanism and flywheel, locked
        fp = np.array([pp.m, pp.R, pp.Ix, pp.Iz, 0, 0, 0, 0, 0, 0, 0, 0, pp.g, 0])
        q = np.array([rng.uniform(-3, 3), rng.uniform(0.4, 2.7), rng.uniform(-3, 3), 0, 0, 0])
        u = np.array([*rng.normal(0, 2, 3), 0, 0, 0])
        tau_d = rng.normal()
        ref = forward_dynamics(pp, q[:3], u[:3], np.array([0.0, tau_d]))
        sub = _locked_accelerations(fp, q, u, np.array([tau_d, 0, 0]))
        assert np.allclose(sub, ref, rtol=1e-12, atol=1e-12)


def _locked_accelerations(fp, q, u, tau):
    """Accelerations of (alpha, beta, gamma) with theta, beta_a, gamma_a locked, from the
    symbolic derivation (rows and columns of the locked coordinates dropped)."""
    f = _lamb()
    args = (*fp, *q, *u, *tau)
    M = np.array(f["M"](*args), float)[:3, :3]
    F = np.array(f["F"](*args), float).ravel()[:3]
    return np.linalg.solve(M, F)


@cache
def _lamb():
    d = derive()
    args = (*d.params, *d.q, *d.u, *d.tau)
    return {"M": sp.lambdify(args, d.mass_matrix), "F": sp.lambdify(args, d.forcing)}


@cache
def _coaxial_lagrange():
    """Independent derivation: a disk carrying two coaxial rotors (mechanism, flywheel)
    centred on its axle, by Lagrange's method with the centre's position as coordinates
    and the no-slip conditions as nonholonomic constraints (Lagrange multipliers)."""
    t = me.dynamicsymbols._t
    X, Y, a, b, c, th, ga = me.dynamicsymbols("X Y a b c th ga")
    m_w, R, Ixw, Izw, m_i, Ixi, Izi, m_f, Ixf, Izf, g, td, ts = sp.symbols(
        "m_w R Ixw Izw m_i Ixi Izi m_f Ixf Izf g td ts")
    N = me.ReferenceFrame("N")
    L = N.orientnew("L", "Body", [a, sp.pi / 2 - b, 0], "ZXY")  # heading, then lean
    D = L.orientnew("D", "Axis", [c, L.y])
    I_ = L.orientnew("I", "Axis", [th, L.y])
    F = I_.orientnew("F", "Axis", [ga, I_.y])
    O = me.Point("O")
    C = O.locatenew("C", X * N.x + Y * N.y + R * sp.sin(b) * N.z)
    C.set_vel(N, C.pos_from(O).dt(N))
    bodies = [me.RigidBody("w", C, D, m_w, (me.inertia(L, Ixw, Izw, Ixw), C)),
              me.RigidBody("i", C, I_, m_i, (me.inertia(I_, Ixi, Izi, Ixi), C)),
              me.RigidBody("f", C, F, m_f, (me.inertia(I_, Ixf, Izf, Ixf), C))]
    for bd in bodies:
        bd.potential_energy = bd.mass * g * R * sp.sin(b)
    Lag = me.Lagrangian(N, *bodies)
    vP = C.vel(N) + D.ang_vel_in(N).cross(-R * L.z)
    cons = [vP.dot(N.x), vP.dot(N.y)]
    assert sp.simplify(vP.dot(N.z)) == 0  # the vertical no-slip condition holds by Z = R sin b
    forces = [(D, td * L.y), (I_, -td * L.y - ts * L.y), (F, ts * L.y)]
    lm = me.LagrangesMethod(Lag, [X, Y, a, b, c, th, ga], forcelist=forces, frame=N,
                            nonhol_coneqs=cons)
    lm.form_lagranges_equations()
    qs = [X, Y, a, b, c, th, ga]
    pq = sp.symbols("X Y a b c th ga")
    pu = sp.symbols("Xd Yd ad bd cd thd gad")
    rep = {q.diff(t): v for q, v in zip(qs, pu, strict=True)}
    rep2 = dict(zip(qs, pq, strict=True))
    Mf = lm.mass_matrix_full.subs(rep).subs(rep2)
    Ff = lm.forcing_full.subs(rep).subs(rep2)
    args = (m_w, R, Ixw, Izw, m_i, Ixi, Izi, m_f, Ixf, Izf, g, td, ts, *pq, *pu)
    return sp.lambdify(args, Mf), sp.lambdify(args, Ff)


def test_coaxial_rotors_against_independent_lagrange_derivation():
    Mf, Ff = _coaxial_lagrange()
    rng = np.random.default_rng(7)
    base = FullParams(l_i=0.0, l_f=0.0)
    for _ in range(8):
        ch = {}
        for body in ("w", "i", "f"):
            k = rng.uniform(0.7, 1.3)
            ch |= {f"m_{body}": getattr(base, f"m_{body}") * rng.uniform(0.7, 1.3),
                   f"Ix_{body}": getattr(base, f"Ix_{body}") * k,
                   f"Iz_{body}": getattr(base, f"Iz_{body}") * k * rng.uniform(0.6, 1.0)}
        p = base.replace(**ch)
        q = np.array([rng.uniform(-3, 3), rng.uniform(0.4, 2.7), rng.uniform(-3, 3),
                      rng.uniform(-3, 3), 0.0, rng.uniform(-3, 3)])
        u = np.array([*rng.normal(0, 2, 4), 0.0, rng.normal(0, 200)])
        tau = np.array([rng.normal(), 0.0, rng.normal(0, 0.3)])
        got = accelerations(p, q, u, tau, tilt_locked=True)
        # Lagrange: state (X, Y, a, b, c, th, ga) and rates; X_dot, Y_dot from the
        # constraints (the contact is at rest)
        a_, b_, ad, bd, gd = q[0], q[1], u[0], u[1], u[2]
        R = p.R
        Xd = R * (gd * np.cos(a_) + ad * np.cos(a_) * np.cos(b_) - bd * np.sin(a_) * np.sin(b_))
        Yd = R * (gd * np.sin(a_) + ad * np.sin(a_) * np.cos(b_) + bd * np.cos(a_) * np.sin(b_))
        args = (p.m_w, R, p.Ix_w, p.Iz_w, p.m_i, p.Ix_i, p.Iz_i, p.m_f, p.Ix_f, p.Iz_f, p.g,
                tau[0], tau[2], 0.0, 0.0, q[0], q[1], q[2], q[3], q[5],
                Xd, Yd, u[0], u[1], u[2], u[3], u[5])
        M = np.array(Mf(*args), float)
        F = np.array(Ff(*args), float).ravel()
        x = np.linalg.solve(M, F)
        qdd = x[7 + 2: 7 + 7]  # (a, b, c, th, ga) accelerations after X, Y
        assert np.allclose(got[[0, 1, 2, 3, 5]], qdd, rtol=1e-9, atol=1e-9 * np.abs(qdd).max())


@pytest.mark.parametrize("factor, stable", [(0.8, False), (0.99, False), (1.01, True),
                                            (1.25, True), (-1.25, True), (-0.8, False)])
def test_standstill_threshold_eigenvalues(factor, stable):
    h = factor * _h_crit(CENTRED)
    sys = linearize_full(CENTRED.replace(flywheel_rate=h / CENTRED.Iz_f))
    ev = np.linalg.eigvals(sys.A)
    if stable:
        assert ev.real.max() < 1e-9  # marginal: the upright is gyroscopically stable
    else:
        assert ev.real.max() > 0.1


@pytest.mark.parametrize("factor, stays_up", [(0.8, False), (1.25, True)])
def test_standstill_threshold_simulated(factor, stays_up):
    p = CENTRED.replace(flywheel_rate=factor * _h_crit(CENTRED) / CENTRED.Iz_f)
    pv = p.vector()
    s0 = state_from(np.array([0, np.pi / 2 + 0.02, 0, 0, 0, 0]),
                    np.array([0, 0, 0, 0, 0, p.flywheel_rate]))
    zero = np.zeros(3)
    sol = solve_ivp(lambda t, y: rhs_compiled(pv, y, zero, True), (0, 10), s0,
                    method="DOP853", rtol=1e-10, atol=1e-10)
    lean = np.abs(sol.y[3] - np.pi / 2)
    if stays_up:  # a bounded nutation (0.02 -> 0.09 rad and back), not a growing one
        half = sol.t > 5.0
        assert lean.max() < 0.15
        assert lean[half].max() < 1.05 * lean[~half].max()
    else:
        assert lean.max() > 0.5


def test_rolling_threshold_both_signs_of_h():
    # ((C + m R^2) Omega + h)(C Omega + h) > m g R A' on a grid of speeds and momenta
    p0 = CENTRED
    C, m, R, A, g = p0.Iz_w, p0.m, p0.R, p0.A_prime, p0.g
    checked = 0
    for Om in np.linspace(-15, 15, 7):
        for h in np.linspace(-2, 2, 9):
            marg = ((C + m * R * R) * Om + h) * (C * Om + h) - m * g * R * A
            if abs(marg) < 0.02:
                continue
            sys = linearize_full(p0.replace(flywheel_rate=h / p0.Iz_f), {"gamma_dot": Om})
            ev = np.linalg.eigvals(sys.A)
            assert (ev.real.max() < 1e-7) == (marg > 0), (Om, h, marg)
            checked += 1
    assert checked > 50


@pytest.mark.parametrize("factor", [1.25, 2.0, 5.0, -3.0])
def test_yaw_friction_destroys_passive_stability(factor):
    p = CENTRED.replace(flywheel_rate=factor * _h_crit(CENTRED) / CENTRED.Iz_f)
    ev0 = np.linalg.eigvals(linearize_full(p).A)
    ev = np.linalg.eigvals(linearize_full(p.replace(c_yaw=0.05)).A)
    assert ev0.real.max() < 1e-9
    assert ev.real.max() > 1e-4
