"""The plant model eq. (1), (2), (16), (17): shapes, energy, kinematics, inertia matrix."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from gyrover import model
from gyrover.params import Params

P = Params()
P_GEN = Params(m=5.0, R=0.2, Ix=0.06, Iz=0.09, g=9.81)  # I_z != 2 I_x
finite = dict(allow_nan=False, allow_infinity=False)


def random_states(rng, shape):
    q = np.stack([rng.uniform(-np.pi, np.pi, shape), rng.uniform(0.2, np.pi - 0.2, shape),
                  rng.uniform(-np.pi, np.pi, shape)], -1)
    qd = rng.uniform(-10.0, 10.0, shape + (3,))
    return q, qd


# ----------------------------------------------------------------------- batch shapes
def test_batch_shapes_and_elementwise_equal():
    """(..., 3) and (..., 8) batches give (...)-shaped results equal to single calls."""
    rng = np.random.default_rng(0)
    shape = (4, 5)
    q, qd = random_states(rng, shape)
    u = rng.normal(size=shape + (2,))
    s = np.concatenate([rng.normal(size=shape + (2,)), q, qd], -1)
    centre = rng.normal(size=shape + (2,))
    out = {
        "M": model.mass_matrix(P, q),
        "N": model.nonlinear_terms(P, q, qd),
        "acc": model.forward_dynamics(P, q, qd, u),
        "vC": model.com_velocity(P, q, qd),
        "A": model.contact_point(P, centre, q),
        "C": model.centre_point(P, centre, q),
        "vA": model.contact_velocity(P, q, qd),
        "E": model.energy(P, q, qd),
        "tau": model.computed_torque(P, q, qd, u),
        "red": model.reduced_dynamics(P, q, qd, u),
        "ds": model.torque_model(P, s, u),
        "dsv": model.velocity_model(P, s, u),
        "bdd": model.lean_acceleration(P, q[..., 1], qd[..., 0], qd[..., 2]),
    }
    expected_shapes = {"M": (3, 3), "N": (3,), "acc": (3,), "vC": (2,), "A": (2,), "C": (2,),
                       "vA": (2,), "E": (), "tau": (2,), "red": (3,), "ds": (8,), "dsv": (8,),
                       "bdd": ()}
    for k, tail in expected_shapes.items():
        assert out[k].shape == shape + tail, k
    for i, j in np.ndindex(*shape):
        single = {
            "M": model.mass_matrix(P, q[i, j]),
            "N": model.nonlinear_terms(P, q[i, j], qd[i, j]),
            "acc": model.forward_dynamics(P, q[i, j], qd[i, j], u[i, j]),
            "vC": model.com_velocity(P, q[i, j], qd[i, j]),
            "A": model.contact_point(P, centre[i, j], q[i, j]),
            "C": model.centre_point(P, centre[i, j], q[i, j]),
            "vA": model.contact_velocity(P, q[i, j], qd[i, j]),
            "E": model.energy(P, q[i, j], qd[i, j]),
            "tau": model.computed_torque(P, q[i, j], qd[i, j], u[i, j]),
            "red": model.reduced_dynamics(P, q[i, j], qd[i, j], u[i, j]),
            "ds": model.torque_model(P, s[i, j], u[i, j]),
            "dsv": model.velocity_model(P, s[i, j], u[i, j]),
            "bdd": model.lean_acceleration(P, q[i, j, 1], qd[i, j, 0], qd[i, j, 2]),
        }
        for k, v in single.items():
            assert np.shape(v) == expected_shapes[k], k
            np.testing.assert_allclose(out[k][i, j], v, rtol=1e-15, atol=1e-300, err_msg=k)


def test_per_run_parameter_rows_and_broadcast_input():
    """Parameters as an (..., 5) array give one model per run; a (2,) input broadcasts."""
    rng = np.random.default_rng(1)
    q, qd = random_states(rng, (3,))
    rows = np.array([P.as_array(), P_GEN.as_array(), P.replace(m=9.0).as_array()])
    u = np.array([0.3, -0.2])
    acc = model.forward_dynamics(rows, q, qd, u)
    M = model.mass_matrix(rows, q)
    s = np.concatenate([np.zeros((3, 2)), q, qd], -1)
    ds = model.torque_model(rows, s, u)
    for i, p in enumerate((P, P_GEN, P.replace(m=9.0))):
        np.testing.assert_allclose(acc[i], model.forward_dynamics(p, q[i], qd[i], u), rtol=1e-15)
        np.testing.assert_allclose(M[i], model.mass_matrix(p, q[i]), rtol=1e-15)
        np.testing.assert_allclose(ds[i], model.torque_model(p, s[i], u), rtol=1e-15)
    # one state (8,), a batch of inputs (3, 2); and a batch of states with one input
    us = rng.normal(size=(3, 2))
    for f in (model.torque_model, model.velocity_model):
        out = f(P, s[0], us)
        assert out.shape == (3, 8)
        for i in range(3):
            np.testing.assert_allclose(out[i], f(P, s[0], us[i]), rtol=1e-15)
        out = f(P, s, us[0])
        assert out.shape == (3, 8)
        for i in range(3):
            np.testing.assert_allclose(out[i], f(P, s[i], us[0]), rtol=1e-15)


@pytest.mark.parametrize(
    "call",
    [
        lambda: model.mass_matrix(P, np.zeros(4)),
        lambda: model.nonlinear_terms(P, np.zeros(3), np.zeros(2)),
        lambda: model.forward_dynamics(P, np.zeros(3), np.zeros(3), np.zeros(3)),
        lambda: model.torque_model(P, np.zeros(7), np.zeros(2)),
        lambda: model.velocity_model(P, np.zeros(8), np.zeros(1)),
        lambda: model.mass_matrix(np.ones(4), np.zeros(3)),
    ],
)
def test_bad_shapes_raise(call):
    with pytest.raises(ValueError):
        call()


def test_torque_model_layout():
    """torque_model: positions integrate rates, (x, y) follow eq. (17), rates eq. (1)."""
    rng = np.random.default_rng(2)
    q, qd = random_states(rng, (10,))
    s = np.concatenate([rng.normal(size=(10, 2)), q, qd], -1)
    u = rng.normal(size=(10, 2))
    ds = model.torque_model(P_GEN, s, u)
    np.testing.assert_array_equal(ds[:, 2:5], qd)
    np.testing.assert_allclose(ds[:, 0:2], model.contact_velocity(P_GEN, q, qd), rtol=1e-15)
    np.testing.assert_allclose(ds[:, 5:8], model.forward_dynamics(P_GEN, q, qd, u), rtol=1e-15)


# ------------------------------------------------------------------ inertia matrix
@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(
    beta=st.floats(1e-3, np.pi - 1e-3, **finite),
    factor=st.floats(0.2, 3.0, **finite),
    ix_frac=st.floats(0.05, 0.5, **finite),
)
def test_mass_matrix_spd_and_block_determinant(beta, factor, ix_frac):
    """M is symmetric positive definite; det of the alpha-gamma block = Ix (Iz + m R^2) sin^2 b."""
    Ix = ix_frac * P.m * P.R**2
    p = P.replace(Ix=Ix, Iz=factor * Ix)
    M = model.mass_matrix(p, np.array([0.4, beta, -1.0]))
    np.testing.assert_array_equal(M, M.T)
    ev = np.linalg.eigvalsh(M)
    assert np.all(ev > 0), ev
    rho = M[0, 0] * M[2, 2] - M[0, 2] ** 2
    expected = p.Ix * (p.Iz + p.m * p.R**2) * np.sin(beta) ** 2
    assert rho == pytest.approx(expected, rel=1e-9)
    # M does not depend on alpha or gamma
    np.testing.assert_array_equal(M, model.mass_matrix(p, np.array([-2.0, beta, 3.0])))


def test_kinetic_energy_is_quadratic_form():
    """T = qd^T M qd / 2, U = m g R sin(beta) (height of the centre)."""
    rng = np.random.default_rng(4)
    q, qd = random_states(rng, (50,))
    M = model.mass_matrix(P_GEN, q)
    T = 0.5 * np.einsum("ni,nij,nj->n", qd, M, qd)
    U = P_GEN.m * P_GEN.g * P_GEN.R * np.sin(q[:, 1])
    np.testing.assert_allclose(model.energy(P_GEN, q, qd), T + U, rtol=1e-13)


# --------------------------------------------------------------------------- energy
def integrate(p, s0, u, t_end, n_eval=401, rtol=1e-12, atol=1e-12):
    u = np.asarray(u, float)
    sol = solve_ivp(lambda t, y: model.torque_model(p, y, u), (0.0, t_end), s0, method="DOP853",
                    rtol=rtol, atol=atol, dense_output=True, t_eval=np.linspace(0, t_end, n_eval))
    assert sol.success
    assert np.all((sol.y[3] > 0.2) & (sol.y[3] < np.pi - 0.2)), "start chosen badly: fell"
    return sol


ENERGY_STARTS = [
    # x, y, alpha, beta, gamma, alpha_dot, beta_dot, gamma_dot
    [0.0, 0.0, 0.0, np.pi / 2 + 0.1, 0.0, 0.5, 0.2, 12.0],
    [1.0, -2.0, 1.0, np.pi / 2 - 0.3, 0.5, -2.0, -0.5, -15.0],
    [0.0, 0.0, -0.5, 1.2, 0.0, 3.0, 1.0, 20.0],
]


@pytest.mark.parametrize("p", [P, P_GEN], ids=["thin", "general"])
@pytest.mark.parametrize("s0", ENERGY_STARTS)
def test_energy_conserved_without_input(p, s0):
    """Zero torques: E = T + U is conserved along eq. (1) (relative drift < 1e-8 over 3 s)."""
    sol = integrate(p, np.array(s0), [0.0, 0.0], 3.0)
    E = model.energy(p, sol.y[2:5].T, sol.y[5:8].T)
    drift = np.max(np.abs(E - E[0])) / abs(E[0])
    print(f"energy drift {drift:.1e}")
    assert drift < 1e-8
    # and the motion is not trivial: the lean and the rates do change
    assert np.ptp(sol.y[3]) > 1e-3 and np.ptp(sol.y[5]) > 1e-3


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(
    beta=st.floats(0.2, np.pi - 0.2, **finite),
    rates=st.tuples(*[st.floats(-10.0, 10.0, **finite)] * 3),
    u=st.tuples(*[st.floats(-5.0, 5.0, **finite)] * 2),
)
def test_power_balance_directional(beta, rates, u):
    """dE/dt = u1 alpha_dot + u2 gamma_dot: E differentiated along the vector field of eq. (1)."""
    s = np.array([0.0, 0.0, 0.3, beta, 0.0, *rates])
    ds = model.torque_model(P_GEN, s, np.array(u))

    def E(x):
        return float(model.energy(P_GEN, x[2:5], x[5:8]))

    h = 1e-4
    dE = (-E(s + 2 * h * ds) + 8 * E(s + h * ds) - 8 * E(s - h * ds) + E(s - 2 * h * ds)) / (12 * h)
    power = u[0] * rates[0] + u[1] * rates[2]
    scale = E(s) + np.sum(np.abs(ds)) + 1.0
    assert abs(dE - power) <= 1e-8 * scale, (dE, power)


@pytest.mark.parametrize("u", [(0.3, 0.0), (0.0, -0.4), (0.2, 0.5)])
def test_power_balance_along_trajectory(u):
    """Constant torques: finite differences of E(t) along a simulated trajectory equal the
    power u1 alpha_dot + u2 gamma_dot."""
    s0 = np.array(ENERGY_STARTS[0])
    sol = integrate(P_GEN, s0, u, 1.0)
    t = np.linspace(0.1, 0.9, 81)
    h = 1e-3

    def E(tt):
        y = sol.sol(tt)
        return model.energy(P_GEN, y[2:5].T, y[5:8].T)

    dE = (-E(t + 2 * h) + 8 * E(t + h) - 8 * E(t - h) + E(t - 2 * h)) / (12 * h)
    y = sol.sol(t)
    power = u[0] * y[5] + u[1] * y[7]
    np.testing.assert_allclose(dE, power, rtol=0, atol=1e-7 * np.max(np.abs(power)))
    assert np.max(np.abs(power)) > 0.1  # the torques do work


# ------------------------------------------------------------- contact kinematics
def _centre_and_contact_trajectory(p, s0, u, t_end):
    """Integrate eq. (1) with the centre (X, Y) from eq. (2) and the contact point from
    eq. (17), both appended to the state."""
    centre0 = model.centre_point(p, s0[0:2], s0[2:5])

    def rhs(t, y):
        s = y[:8]
        ds = model.torque_model(p, s, np.asarray(u, float))
        vC = model.com_velocity(p, s[2:5], s[5:8])
        return np.concatenate([ds, vC])

    sol = solve_ivp(rhs, (0.0, t_end), np.concatenate([s0, centre0]), method="DOP853",
                    rtol=1e-12, atol=1e-12, dense_output=True)
    assert sol.success
    return sol


def test_contact_velocity_eq17_and_printed_eq16_sign():
    """Along a trajectory, d/dt contact_point(centre, q) equals eq. (17), and the contact point
    integrated with eq. (17) is contact_point of the centre integrated with eq. (2). The
    printed eq. (16), y_a = Y - R cos(a) cos(b), does NOT differentiate to eq. (17)."""
    s0 = np.array([0.5, -0.3, 0.7, np.pi / 2 + 0.35, 0.0, 1.5, -0.8, 9.0])
    sol = _centre_and_contact_trajectory(P_GEN, s0, (0.1, 0.2), 2.0)
    t = np.linspace(0.05, 1.95, 96)
    h = 1e-3

    def contact(tt):
        y = sol.sol(tt)
        return model.contact_point(P_GEN, y[8:10].T, y[2:5].T)

    def contact_printed(tt):
        y = sol.sol(tt)
        a, b = y[2], y[3]
        X, Y = y[8], y[9]
        return np.column_stack([X - P_GEN.R * np.sin(a) * np.cos(b),
                                Y - P_GEN.R * np.cos(a) * np.cos(b)])

    def fd(f):
        return (-f(t + 2 * h) + 8 * f(t + h) - 8 * f(t - h) + f(t - 2 * h)) / (12 * h)

    y = sol.sol(t)
    v17 = model.contact_velocity(P_GEN, y[2:5].T, y[5:8].T)
    scale = np.max(np.abs(v17))
    err = np.max(np.abs(fd(contact) - v17))
    err_printed = np.max(np.abs(fd(contact_printed) - v17))
    print(f"eq. (17) vs d/dt contact: {err:.1e}; printed eq. (16): {err_printed:.1e} "
          f"(scale {scale:.2f})")
    assert err < 1e-7 * scale
    assert err_printed > 1e-2 * scale  # the printed sign is wrong
    # integrated contact point (eq. 17, states x, y) equals contact_point of integrated centre
    np.testing.assert_allclose(y[0:2].T, contact(t), rtol=0, atol=1e-9)
    # and the x component of the printed eq. (16) is right (only the y sign is wrong)
    np.testing.assert_allclose(fd(contact_printed)[:, 0], v17[:, 0], rtol=0, atol=1e-7 * scale)


def test_contact_velocity_is_rolling_velocity():
    """Eq. (17): the contact point moves along the heading with speed R gamma_dot, regardless of
    the lean and heading rates."""
    rng = np.random.default_rng(6)
    q, qd = random_states(rng, (100,))
    v = model.contact_velocity(P, q, qd)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), P.R * np.abs(qd[:, 2]), rtol=1e-13)
    np.testing.assert_allclose(v[:, 0] * np.sin(q[:, 0]) - v[:, 1] * np.cos(q[:, 0]), 0.0,
                               atol=1e-13)
    qd2 = qd.copy()
    qd2[:, :2] = rng.normal(size=(100, 2))
    np.testing.assert_array_equal(model.contact_velocity(P, q, qd2), v)
