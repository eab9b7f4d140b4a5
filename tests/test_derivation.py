"""The numeric model (gyrover.model) against the independent Kane derivation.

The derivation (gyrover.derivation, sympy.physics.mechanics) builds the rolling disk
from the frames of shared/paper/conventions.md; the numeric model is written from the
equations. They must agree for any I_z, and the paper's printed eq. (1) must agree with
both when I_z = 2 I_x (thin disk) and only then.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
import sympy.physics.mechanics as me
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gyrover import model
from gyrover.derivation import derive, evaluate, numeric_functions
from gyrover.params import Params

RTOL = 1e-9
IZ_FACTORS = (2.0, 1.3, 3.0)
BASE = Params()


@pytest.fixture(scope="module")
def deriv():
    """The sympy derivation and its lambdified functions (about 3 s, once per module)."""
    return derive(), numeric_functions()


def params_for(factor: float, base: Params = BASE) -> Params:
    return base.replace(Iz=factor * base.Ix)


def random_states(rng: np.random.Generator, n: int):
    q = np.column_stack(
        [rng.uniform(-np.pi, np.pi, n), rng.uniform(0.2, np.pi - 0.2, n),
         rng.uniform(-np.pi, np.pi, n)]
    )
    qd = rng.uniform(-10.0, 10.0, (n, 3))
    return q, qd


def close(a, b, rtol=RTOL):
    """|a - b| <= rtol * max|b| (relative to the size of the whole vector/matrix)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(np.max(np.abs(b)), 1e-300)
    return np.max(np.abs(a - b)) <= rtol * scale


# ------------------------------------------------------------ printed eq. (1), literally
def paper_M(p: Params, q):
    """M of eq. (1) exactly as printed (thin disk, no I_z anywhere)."""
    Ix, m, R = p.Ix, p.m, p.R
    Sb, Cb = np.sin(q[1]), np.cos(q[1])
    M11 = Ix * Sb**2 + (2 * Ix + m * R**2) * Cb**2
    M13 = (2 * Ix + m * R**2) * Cb
    M22 = Ix + m * R**2
    M33 = 2 * Ix + m * R**2
    return np.array([[M11, 0, M13], [0, M22, 0], [M13, 0, M33]])


def paper_N(p: Params, q, qd):
    """N of eq. (1) exactly as printed."""
    Ix, m, R, g = p.Ix, p.m, p.R, p.g
    b = q[1]
    Sb, Cb, S2b = np.sin(b), np.cos(b), np.sin(2 * b)
    ad, bd, gd = qd
    N1 = (Ix + m * R**2) * S2b * ad * bd + 2 * Ix * Sb * bd * gd
    N2 = -m * g * R * Cb - (2 * Ix + m * R**2) * Sb * ad * gd - (Ix + m * R**2) * Cb * Sb * ad**2
    N3 = 2 * (Ix + m * R**2) * Sb * ad * bd
    return np.array([N1, N2, N3])


def paper_com_velocity(p: Params, q, qd):
    """Eq. (2) as printed."""
    R = p.R
    a, b = q[0], q[1]
    ad, bd, gd = qd
    Sa, Ca, Sb, Cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    return np.array([R * (gd * Ca + ad * Ca * Cb - bd * Sa * Sb),
                     R * (gd * Sa + ad * Sa * Cb + bd * Ca * Sb)])


# ----------------------------------------------------------------------------- tests
def test_derivation_structure(deriv):
    """M is symmetric with the sparsity of eq. (1); F is N + B tau with B constant."""
    d, _ = deriv
    M = d.mass_matrix
    assert sp.simplify(M - M.T) == sp.zeros(3, 3)
    for i, j in [(0, 1), (1, 0), (1, 2), (2, 1)]:
        assert sp.simplify(M[i, j]) == 0
    assert sp.simplify(M[1, 1] - (d.params[2] + d.params[0] * d.params[1] ** 2)) == 0
    Bsym = d.forcing.jacobian(sp.Matrix(d.tau))
    assert sp.simplify(Bsym - sp.Matrix(model.B)) == sp.zeros(3, 2)
    # F is affine in tau (no tau left in the Jacobian, nor in N)
    assert not (Bsym.free_symbols & set(d.tau))
    N0 = d.forcing.subs({d.tau[0]: 0, d.tau[1]: 0})
    assert sp.simplify(d.forcing - N0 - Bsym * sp.Matrix(d.tau)) == sp.zeros(3, 1)


def test_numeric_B_is_dF_dtau(deriv):
    """B of the model equals dF/dtau of the derivation, evaluated at random states."""
    rng = np.random.default_rng(11)
    p = params_for(1.3).as_array()
    q, qd = random_states(rng, 20)
    for qi, qdi in zip(q, qd, strict=True):
        _, F0, _ = evaluate(p, qi, qdi, (0.0, 0.0))
        cols = [evaluate(p, qi, qdi, tau)[1] - F0 for tau in ((1.0, 0.0), (0.0, 1.0))]
        np.testing.assert_allclose(np.column_stack(cols), model.B, rtol=0, atol=1e-12)
    # and the model's forward dynamics responds to torques through exactly this B
    u = rng.normal(size=(20, 2))
    acc_u = model.forward_dynamics(p, q, qd, u)
    acc_0 = model.forward_dynamics(p, q, qd, np.zeros(2))
    Mn = model.mass_matrix(p, q)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", Mn, acc_u - acc_0),
                               (model.B @ u.T).T, rtol=0, atol=1e-10)


@pytest.mark.parametrize("factor", IZ_FACTORS)
def test_M_and_N_match_derivation_many_states(deriv, factor):
    """M and N of gyrover.model equal the Kane derivation to 1e-9 (500 random states)."""
    p = params_for(factor)
    pa = p.as_array()
    rng = np.random.default_rng(int(factor * 1000))
    q, qd = random_states(rng, 500)
    Mn = model.mass_matrix(p, q)
    Nn = model.nonlinear_terms(p, q, qd)
    worst_M = worst_N = 0.0
    for i in range(len(q)):
        Ms, Fs, _ = evaluate(pa, q[i], qd[i], (0.0, 0.0))
        assert close(Mn[i], Ms), (q[i], qd[i])
        assert close(Nn[i], Fs), (q[i], qd[i])
        worst_M = max(worst_M, np.max(np.abs(Mn[i] - Ms)) / np.max(np.abs(Ms)))
        worst_N = max(worst_N, np.max(np.abs(Nn[i] - Fs)) / np.max(np.abs(Fs)))
    print(f"Iz={factor}*Ix: worst relative error M {worst_M:.1e}, N {worst_N:.1e}")


@pytest.mark.parametrize("factor", IZ_FACTORS)
def test_forward_dynamics_matches_derivation(deriv, factor):
    """forward_dynamics solves the derivation's M qdd = F(tau) (random states and torques)."""
    p = params_for(factor)
    pa = p.as_array()
    rng = np.random.default_rng(7 + int(10 * factor))
    q, qd = random_states(rng, 200)
    u = rng.uniform(-5.0, 5.0, (200, 2))
    acc = model.forward_dynamics(p, q, qd, u)
    for i in range(len(q)):
        Ms, Fs, _ = evaluate(pa, q[i], qd[i], u[i])
        assert close(acc[i], np.linalg.solve(Ms, Fs)), (q[i], qd[i], u[i])


finite = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=200, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    m=st.floats(0.5, 50.0, **finite),
    R=st.floats(0.05, 1.0, **finite),
    ix_frac=st.floats(0.05, 0.5, **finite),  # Ix = ix_frac m R^2
    factor=st.floats(0.5, 3.0, **finite),  # Iz = factor Ix
    g=st.floats(1.0, 20.0, **finite),
    q=st.tuples(st.floats(-np.pi, np.pi, **finite), st.floats(0.2, np.pi - 0.2, **finite),
                st.floats(-np.pi, np.pi, **finite)),
    qd=st.tuples(*[st.floats(-10.0, 10.0, **finite)] * 3),
    u=st.tuples(*[st.floats(-10.0, 10.0, **finite)] * 2),
)
def test_model_matches_derivation_hypothesis(deriv, m, R, ix_frac, factor, g, q, qd, u):
    """Random parameters (any I_z) and states: M, N, qdd, centre velocity all agree."""
    Ix = ix_frac * m * R**2
    p = Params(m=m, R=R, Ix=Ix, Iz=factor * Ix, g=g)
    pa = p.as_array()
    q, qd, u = np.array(q), np.array(qd), np.array(u)
    Ms, F0, vC = evaluate(pa, q, qd, (0.0, 0.0))
    _, Fu, _ = evaluate(pa, q, qd, u)
    assert close(model.mass_matrix(p, q), Ms)
    assert close(model.nonlinear_terms(p, q, qd), F0)
    assert close(model.forward_dynamics(p, q, qd, u), np.linalg.solve(Ms, Fu))
    assert close(model.com_velocity(p, q, qd), vC[:2])


@pytest.mark.parametrize("factor", IZ_FACTORS)
def test_com_velocity_eq2_matches_derivation(deriv, factor):
    """Eq. (2) (gyrover.model.com_velocity) is the derivation's centre velocity; the
    vertical component is d/dt of the centre height R sin(beta)."""
    p = params_for(factor)
    pa = p.as_array()
    rng = np.random.default_rng(3)
    q, qd = random_states(rng, 200)
    v = model.com_velocity(p, q, qd)
    for i in range(len(q)):
        _, _, vC = evaluate(pa, q[i], qd[i], (0.0, 0.0))
        assert close(v[i], vC[:2])
        assert close(vC[2], p.R * np.cos(q[i, 1]) * qd[i, 1])
        assert close(v[i], paper_com_velocity(p, q[i], qd[i]))  # eq. (2) as printed is right


def test_contact_point_matches_derivation(deriv):
    """contact_point / centre_point: A - C is the derivation's contact_from_centre (-R L.z)."""
    _, f = deriv
    p = Params(R=0.23)
    rng = np.random.default_rng(5)
    q, _ = random_states(rng, 200)
    centre = rng.uniform(-5.0, 5.0, (200, 2))
    A = model.contact_point(p, centre, q)
    for i in range(len(q)):
        rel = np.array(f["contact"](*p.as_array(), *q[i]), dtype=float).ravel()
        np.testing.assert_allclose(A[i] - centre[i], rel, rtol=0, atol=1e-14)
    np.testing.assert_allclose(model.centre_point(p, A, q), centre, rtol=0, atol=1e-14)
    # the horizontal distance from centre to contact is the projection R |cos(beta)|
    np.testing.assert_allclose(np.linalg.norm(A - centre, axis=1), p.R * np.abs(np.cos(q[:, 1])),
                               rtol=1e-12, atol=1e-15)


def test_reduced_coefficients_match_derivation(deriv):
    """G_m, I_m, J_m (general I_z) are the beta-row coefficients of the derivation:
    F2/M22 = -G_m cos b - I_m cos b sin b ad^2 - J_m sin b ad gd."""
    d, _ = deriv
    m, R, Ix, Iz, g = d.params
    a, b, c = d.q
    ad, bd, gd = d.qd
    Gm, Im, Jm = sp.symbols("G_m I_m J_m")
    row = sp.expand(sp.expand_trig(d.forcing[1].subs({d.tau[0]: 0, d.tau[1]: 0})
                                   / d.mass_matrix[1, 1]))
    target = -Gm * sp.cos(b) - Im * sp.cos(b) * sp.sin(b) * ad**2 - Jm * sp.sin(b) * ad * gd
    M22 = Ix + m * R**2
    sol = {Gm: m * g * R / M22, Im: (Iz - Ix + m * R**2) / M22, Jm: (Iz + m * R**2) / M22}
    assert sp.simplify(row - sp.expand(target.subs(sol))) == 0
    for factor in IZ_FACTORS:
        p = params_for(factor)
        vals = dict(zip(d.params, p.as_array(), strict=True))
        expected = [float(sol[k].subs(vals)) for k in (Gm, Im, Jm)]
        np.testing.assert_allclose(model.reduced_coefficients(p), expected, rtol=1e-14)
        np.testing.assert_allclose((p.Gm, p.Im, p.Jm), expected, rtol=1e-14)


def test_paper_printed_eq1_right_for_thin_disk_only(deriv):
    """Eq. (1) as printed (literal expressions above) equals the derivation for I_z = 2 I_x;
    for I_z != 2 I_x the printed formulas are wrong, while gyrover.model stays right."""
    rng = np.random.default_rng(2024)
    q, qd = random_states(rng, 100)
    for factor in IZ_FACTORS:
        p = params_for(factor)
        pa = p.as_array()
        ok_paper = []
        for i in range(len(q)):
            Ms, Fs, _ = evaluate(pa, q[i], qd[i], (0.0, 0.0))
            ok_paper.append(close(paper_M(p, q[i]), Ms) and close(paper_N(p, q[i], qd[i]), Fs))
            assert close(model.mass_matrix(p, q[i]), Ms)
            assert close(model.nonlinear_terms(p, q[i], qd[i]), Fs)
        if factor == 2.0:
            assert all(ok_paper)
        else:
            assert not any(ok_paper), f"printed eq. (1) should fail for Iz = {factor} Ix"


def test_paper_printed_eq1_symbolically_thin_disk(deriv):
    """The same statement as an identity: substitute I_z = 2 I_x into the derivation."""
    d, _ = deriv
    m, R, Ix, Iz, g = d.params
    b = d.q[1]
    ad, bd, gd = d.qd
    Sb, Cb, S2b = sp.sin(b), sp.cos(b), sp.sin(2 * b)
    M_print = sp.Matrix([
        [Ix * Sb**2 + (2 * Ix + m * R**2) * Cb**2, 0, (2 * Ix + m * R**2) * Cb],
        [0, Ix + m * R**2, 0],
        [(2 * Ix + m * R**2) * Cb, 0, 2 * Ix + m * R**2],
    ])
    N_print = sp.Matrix([
        (Ix + m * R**2) * S2b * ad * bd + 2 * Ix * Sb * bd * gd,
        -m * g * R * Cb - (2 * Ix + m * R**2) * Sb * ad * gd - (Ix + m * R**2) * Cb * Sb * ad**2,
        2 * (Ix + m * R**2) * Sb * ad * bd,
    ])
    N_der = d.forcing.subs({d.tau[0]: 0, d.tau[1]: 0})
    thin = {Iz: 2 * Ix}
    assert sp.simplify(d.mass_matrix.subs(thin) - M_print) == sp.zeros(3, 3)
    assert sp.simplify(N_der.subs(thin) - N_print) == sp.zeros(3, 1)
    assert sp.simplify(N_der - N_print) != sp.zeros(3, 1)  # not an identity for general I_z


def test_sec2_gyroscopic_precession_T_equals_J_omega_cross_Omega(deriv):
    # Sec. 2: T = J omega x Omega. For a spinning wheel (J = I_z, spin omega = gamma_dot
    # about the axis L.y) precessing at Omega = alpha_dot about Z, the torque's component
    # along the lean direction (the partial angular velocity of beta_dot is -A.x) is the
    # alpha_dot gamma_dot term of the lean row of eq. (1) once the rolling part (m R^2) is
    # removed (m = 0).
    d, _ = deriv
    a, b, c = d.q
    ad, bd, gd = d.qd
    m, R, Ix, Iz, g = d.params
    N = me.ReferenceFrame("N")
    A = N.orientnew("A", "Axis", [a, N.z])
    L = A.orientnew("L", "Axis", [sp.pi / 2 - b, A.x])
    T = (Iz * gd * L.y).cross(ad * N.z)
    gyro = sp.simplify(T.dot(-A.x))
    F2 = sp.expand(d.forcing[1].subs({m: 0, d.tau[0]: 0, d.tau[1]: 0}))
    assert sp.simplify(F2.coeff(ad).coeff(gd) * ad * gd - gyro) == 0
    assert gyro != 0
    # with mass, the rolling contact adds m R^2 to the same term: -(I_z + m R^2) S_b ad gd
    F2m = sp.expand(d.forcing[1].subs({d.tau[0]: 0, d.tau[1]: 0}))
    assert sp.simplify(F2m.coeff(ad).coeff(gd) + (Iz + m * R**2) * sp.sin(b)) == 0
