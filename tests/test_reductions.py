"""From eq. (1) to eq. (6): the computed-torque transform of eqs. (3)-(5), and eq. (18)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from gyrover import model
from gyrover.params import Params

THIN = Params()
GEN = Params(m=5.0, R=0.2, Ix=0.06, Iz=0.078, g=9.81)  # I_z = 1.3 I_x
finite = dict(allow_nan=False, allow_infinity=False)

state = st.tuples(
    st.floats(-np.pi, np.pi, **finite), st.floats(0.2, np.pi - 0.2, **finite),
    st.floats(-np.pi, np.pi, **finite),
    *[st.floats(-10.0, 10.0, **finite)] * 3,
)
pair = st.tuples(*[st.floats(-20.0, 20.0, **finite)] * 2)


def rel_close(a, b, rtol=1e-9):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.max(np.abs(a - b)) <= rtol * max(np.max(np.abs(b)), 1.0)


@pytest.mark.parametrize("p", [THIN, GEN], ids=["thin", "general"])
@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(x=state, u56=pair)
def test_computed_torque_gives_eq6(p, x, u56):
    """Torques computed_torque(u5, u6) in eq. (1) give alpha_ddot = u5, gamma_ddot = u6 and
    beta_ddot = lean_acceleration (eq. 6), i.e. reduced_dynamics."""
    q, qd = np.array(x[:3]), np.array(x[3:])
    u56 = np.array(u56)
    tau = model.computed_torque(p, q, qd, u56)
    acc = model.forward_dynamics(p, q, qd, tau)
    bdd = model.lean_acceleration(p, q[1], qd[0], qd[2])
    assert rel_close(acc, [u56[0], bdd, u56[1]])
    assert rel_close(acc, model.reduced_dynamics(p, q, qd, u56))


@pytest.mark.parametrize("p", [THIN, GEN], ids=["thin", "general"])
@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(x=state, u=pair)
def test_eqs_3_to_5_step_by_step(p, x, u):
    """Eq. (3): u3 = u1 + N1, u4 = u2 + N3 (cancel_nonlinear); eq. (5): (u5, u6) = the
    inverse alpha-gamma block of M applied to (u3, u4) (decouple). For ANY torque u these
    are the accelerations eq. (1) produces; and they invert computed_torque."""
    q, qd, u = np.array(x[:3]), np.array(x[3:]), np.array(u)
    u34 = model.cancel_nonlinear(p, q, qd, u)
    N = model.nonlinear_terms(p, q, qd)
    np.testing.assert_allclose(u34, [u[0] + N[0], u[1] + N[2]], rtol=1e-15)
    u56 = model.decouple(p, q, u34)
    acc = model.forward_dynamics(p, q, qd, u)
    assert rel_close(u56, acc[[0, 2]])
    # the first and third rows of eq. (4): M11 add + M13 gdd = u3, M31 add + M33 gdd = u4
    M = model.mass_matrix(p, q)
    assert rel_close(M[[0, 2]][:, [0, 2]] @ u56, u34)
    # and the round trip through computed_torque recovers the torque
    assert rel_close(model.computed_torque(p, q, qd, u56), u)


def _printed_eq6_bdd(p, beta, ad, gd):
    """beta_ddot of eqs. (4)/(5)/(6)/(18) exactly as printed: I_m C_b S_b alpha_dot (no square),
    with the paper's coefficients I_m = (Ix + mR^2)/M22, J_m = (2Ix + mR^2)/M22."""
    M22 = p.Ix + p.m * p.R**2
    Gm = p.m * p.g * p.R / M22
    Im = (p.Ix + p.m * p.R**2) / M22
    Jm = (2 * p.Ix + p.m * p.R**2) / M22
    Cb, Sb = np.cos(beta), np.sin(beta)
    return -Gm * Cb - Im * Cb * Sb * ad - Jm * Sb * ad * gd


def _corrected_eq6_bdd(p, beta, ad, gd):
    """The same with alpha_dot squared (thin-disk coefficients, as the paper defines them)."""
    M22 = p.Ix + p.m * p.R**2
    Gm = p.m * p.g * p.R / M22
    Im = (p.Ix + p.m * p.R**2) / M22
    Jm = (2 * p.Ix + p.m * p.R**2) / M22
    Cb, Sb = np.cos(beta), np.sin(beta)
    return -Gm * Cb - Im * Cb * Sb * ad**2 - Jm * Sb * ad * gd


def test_printed_eq6_missing_square_disagrees_with_eq1():
    """The paper's eq. (4)/(5)/(6)/(18) lean row (I_m C_b S_b alpha_dot) is not the beta row of
    eq. (1); with alpha_dot squared it is (thin disk, where the paper's coefficients hold)."""
    p = THIN
    rng = np.random.default_rng(42)
    n = 2000
    q = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(0.2, np.pi - 0.2, n),
                         rng.uniform(-np.pi, np.pi, n)])
    qd = rng.uniform(-10.0, 10.0, (n, 3))
    bdd1 = model.forward_dynamics(p, q, qd, np.zeros(2))[:, 1]
    scale = np.maximum(np.abs(bdd1), 1.0)
    printed = _printed_eq6_bdd(p, q[:, 1], qd[:, 0], qd[:, 2])
    corrected = _corrected_eq6_bdd(p, q[:, 1], qd[:, 0], qd[:, 2])
    assert np.all(np.abs(corrected - bdd1) <= 1e-12 * scale)
    np.testing.assert_allclose(model.lean_acceleration(p, q[:, 1], qd[:, 0], qd[:, 2]), bdd1,
                               rtol=1e-12, atol=1e-12)
    # the print is wrong wherever ad differs from 0 and 1 and the lean is not upright
    wrong = np.abs(printed - bdd1) > 1e-6 * scale
    assert wrong.mean() > 0.99
    # it agrees only where ad^2 = ad (ad = 0 or 1) or cos b sin b = 0, and the difference
    # is exactly the missing square: I_m cos b sin b (ad^2 - ad)
    for ad in (0.0, 1.0, -1.0, 0.5, 2.0, 7.0):
        diff = _printed_eq6_bdd(p, 1.1, ad, 3.0) - model.lean_acceleration(p, 1.1, ad, 3.0)
        expected = p.Im * np.cos(1.1) * np.sin(1.1) * (ad * ad - ad)
        assert diff == pytest.approx(expected, rel=1e-12, abs=1e-13)
        assert (abs(diff) > 1e-3) == (ad not in (0.0, 1.0))
    for ad in (-1.0, 0.5, 2.0):  # upright, cos b = 0: the I_m term vanishes either way
        assert _printed_eq6_bdd(p, np.pi / 2, ad, 3.0) == pytest.approx(
            float(model.lean_acceleration(p, np.pi / 2, ad, 3.0)), abs=1e-12)


def test_eq15_consistent_with_corrected_eq6():
    """Eq. (15), printed with alpha_dot squared, inverts the corrected eq. (6) for gamma_dot
    (the paper's own eq. 15 supports the correction)."""
    p = GEN
    rng = np.random.default_rng(8)
    b = rng.uniform(0.3, np.pi - 0.3, 100)
    ad = rng.uniform(0.2, 5.0, 100) * rng.choice([-1, 1], 100)
    gd = rng.uniform(-10, 10, 100)
    bdd = model.lean_acceleration(p, b, ad, gd)
    gd15 = (bdd + p.Gm * np.cos(b) + p.Im * np.cos(b) * np.sin(b) * ad**2) / (
        -p.Jm * np.sin(b) * ad)
    np.testing.assert_allclose(gd15, gd, rtol=1e-10, atol=1e-10)


def _u56_law(t, s):
    """A smooth, state- and time-dependent pair of accelerations for the comparison runs: the
    wheel rolls at about 15 rad/s and steers into the lean (alpha_dot -> 6 e + 2 e'), so it
    stays up while it weaves."""
    e = s[3] - np.pi / 2
    return np.array([5.0 * (6.0 * e + 2.0 * s[6] - s[5]) + 0.5 * np.sin(2.0 * t),
                     0.8 * np.cos(1.3 * t) - 0.5 * (s[7] - 15.0)])


@pytest.mark.parametrize("p", [THIN, GEN], ids=["thin", "general"])
def test_torque_model_with_transformed_input_equals_eq6(p):
    """Simulate eq. (1) (torque_model) driven by computed_torque(u5, u6) and, separately,
    eq. (6) itself (alpha_ddot = u5, gamma_ddot = u6, beta_ddot = lean_acceleration): over 4 s
    the trajectories agree."""
    s0 = np.array([0.2, -0.1, 0.3, np.pi / 2 + 0.25, 0.0, 0.8, -0.3, 15.0])

    def rhs1(t, s):
        u56 = _u56_law(t, s)
        tau = model.computed_torque(p, s[2:5], s[5:8], u56)
        return model.torque_model(p, s, tau)

    def rhs6(t, s):
        u56 = _u56_law(t, s)
        acc = model.reduced_dynamics(p, s[2:5], s[5:8], u56)
        return np.concatenate([model.contact_velocity(p, s[2:5], s[5:8]), s[5:8], acc])

    t_eval = np.linspace(0.0, 4.0, 201)
    kw = dict(method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t_eval)
    y1 = solve_ivp(rhs1, (0.0, 4.0), s0, **kw).y
    y6 = solve_ivp(rhs6, (0.0, 4.0), s0, **kw).y
    assert np.all((y1[3] > 0.3) & (y1[3] < np.pi - 0.3))
    err = np.max(np.abs(y1 - y6))
    print(f"eq. (1)+transform vs eq. (6): max state difference {err:.1e}")
    assert err < 1e-8
    # the run is not trivial (the lean moves by a good fraction of its range)
    assert np.ptp(y1[3]) > 0.1


@pytest.mark.parametrize("p", [THIN, GEN], ids=["thin", "general"])
@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(x=state, cmd=pair, stale=pair)
def test_velocity_model_eq18(p, x, cmd, stale):
    """Eq. (18): with alpha_dot, gamma_dot equal to the commands, beta_ddot is that of eq. (1);
    the rates are the commands (whatever the state slots hold), the contact point follows
    eq. (17) with gamma_dot = u_gamma, and the rate slots have zero derivative."""
    q, qd = np.array(x[:3]), np.array(x[3:])
    u = np.array(cmd)
    s = np.concatenate([[0.1, 0.2], q, [u[0], qd[1], u[1]]])
    ds = model.velocity_model(p, s, u)
    bdd1 = model.forward_dynamics(p, q, np.array([u[0], qd[1], u[1]]), np.zeros(2))[1]
    assert rel_close(ds[6], bdd1)
    assert ds[2] == u[0] and ds[4] == u[1] and ds[3] == qd[1]
    assert ds[5] == 0.0 and ds[7] == 0.0
    np.testing.assert_allclose(ds[:2], model.contact_velocity(p, q, [u[0], qd[1], u[1]]),
                               rtol=1e-15)
    # the rate slots are ignored: the commands are the rates
    s_stale = s.copy()
    s_stale[[5, 7]] = stale
    np.testing.assert_array_equal(model.velocity_model(p, s_stale, u), ds)
    # and beta_ddot of eq. (1) does not depend on the torques (no input on the beta row)
    assert rel_close(model.forward_dynamics(p, q, np.array([u[0], qd[1], u[1]]),
                                            np.array([3.0, -2.0]))[1], bdd1)
