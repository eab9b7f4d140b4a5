"""The error dynamics of Secs. 5-6 (gyrover.control.geometry) against finite differences.

Trajectories are simulated with the plant of eq. (18) (``velocity_deriv_k``: the contact
point moves by eq. (17)) under smooth, time-varying rate commands, integrated with a
tight adaptive solver and read through its dense output; each derived rate is compared
with a central finite difference of the corresponding quantity along the trajectory.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gyrover.control import geometry as geo
from gyrover.model import velocity_deriv_k
from gyrover.params import Params

P = Params()
PP = P.as_array()
R = P.R
H = 1e-5  # finite-difference step [s]
FD_RTOL = 1e-6


def inputs(t, w):
    """Smooth rate commands (u_alpha, u_gamma); w selects one of several families."""
    a1, a2, f1, f2, g0, g1 = w
    return np.array([a1 * np.sin(f1 * t) + a2, g0 + g1 * np.cos(f2 * t)])


def trajectory(s0, w, duration=6.0):
    def rhs(t, y):
        ds = np.empty(8)
        velocity_deriv_k(PP, y, inputs(t, w), ds)
        return ds

    sol = solve_ivp(rhs, (0.0, duration), s0, method="DOP853", rtol=1e-12, atol=1e-12,
                    dense_output=True)
    assert sol.success
    return sol.sol


CASES = [
    # s0 (x, y, alpha, beta, gamma, ad, bd, gd), input family
    (np.array([3.0, 4.0, 0.3, np.pi / 2, 0, 0, 0, 0]), (1.5, 0.2, 1.3, 0.7, 6.0, 2.0)),
    (np.array([-2.0, 1.0, 2.5, np.pi / 2, 0, 0, 0, 0]), (2.5, -0.5, 0.9, 1.9, -4.0, 3.0)),
    (np.array([0.4, -0.3, -1.0, np.pi / 2, 0, 0, 0, 0]), (3.0, 0.0, 2.1, 0.4, 2.0, 5.0)),
]
GOAL = (0.7, -1.2)
P1, P2 = (0.5, -0.5), (4.0, 2.0)


def _samples(sol, duration=6.0, n=60):
    t = np.linspace(0.3, duration - 0.3, n)
    return t, sol(t).T, sol(t + H).T, sol(t - H).T


def _fd(f, sp, sm, unwrap=False):
    diff = f(sp) - f(sm)
    if unwrap:
        diff = geo.wrap_k(diff)
    return diff / (2 * H)


def _assert_close(rate, fd, name):
    scale = max(np.max(np.abs(fd)), 1e-9)
    err = np.max(np.abs(rate - fd)) / scale
    assert err < FD_RTOL, f"{name}: relative mismatch {err:.2e}"


@pytest.mark.parametrize("s0,w", CASES)
def test_polar_rates_match_finite_differences(s0, w):
    sol = trajectory(s0, w)
    t, s, sp, sm = _samples(sol)
    u = np.array([inputs(ti, w) for ti in t])
    rates = geo.polar_rates(s, u, R, GOAL)
    for name, key, wrap in (("e_dot", "e", False), ("psi_dot", "psi", True)):
        fd = _fd(lambda x, key=key: geo.polar_errors(x, GOAL)[key], sp, sm, unwrap=wrap)
        _assert_close(rates[name], fd, name)


@pytest.mark.parametrize("s0,w", CASES)
def test_printed_psi_rate_is_wrong_by_the_missing_R(s0, w):
    """Eq. (19) as printed (no R in the psi' term) does not match the kinematics."""
    sol = trajectory(s0, w)
    t, s, sp, sm = _samples(sol)
    u = np.array([inputs(ti, w) for ti in t])
    pe = geo.polar_errors(s, GOAL)
    _, psi_printed = geo.polar_rates_printed_k(pe["e"], pe["psi"], u[:, 0], u[:, 1])
    fd = _fd(lambda x: geo.polar_errors(x, GOAL)["psi"], sp, sm, unwrap=True)
    err = np.max(np.abs(psi_printed - fd)) / np.max(np.abs(fd))
    assert err > 1e-2
    # ... and it becomes right exactly when the R is put back
    _, psi_fixed = geo.polar_rates_printed_k(pe["e"], pe["psi"], u[:, 0], R * u[:, 1])
    _assert_close(psi_fixed, fd, "psi_dot with R")


@pytest.mark.parametrize("s0,w", CASES)
def test_line_rates_match_finite_differences(s0, w):
    sol = trajectory(s0, w)
    t, s, sp, sm = _samples(sol)
    u = np.array([inputs(ti, w) for ti in t])
    rates = geo.line_rates(s, u, R, P2, P1)
    for name, key, wrap in (
        ("r_dot", "r", False), ("theta_dot", "theta", True), ("n_dot", "n", False),
        ("e_dot", "e", False), ("d_dot", "d", False), ("p_dot", "p", False),
        ("chi_dot", "chi", True),
    ):
        fd = _fd(lambda x, key=key: geo.line_errors(x, P2, P1)[key], sp, sm, unwrap=wrap)
        ok = np.ones(len(t), bool)
        if key == "e":  # |n| is not differentiable where the robot crosses the line
            ok = np.abs(geo.line_errors(s, P2, P1)["n"]) > 10 * H * 5.0
        _assert_close(rates[name][ok], fd[ok], name)


@pytest.mark.parametrize("s0,w", CASES)
def test_printed_line_products(s0, w):
    """The printed products e e' = r R u_g S(phi-a) S(phi-theta) and d d' = p R u_g."""
    sol = trajectory(s0, w)
    t, s, sp, sm = _samples(sol)
    u = np.array([inputs(ti, w) for ti in t])
    q = geo.line_errors(s, P2, P1)
    alpha = s[:, 2]
    ee = q["r"] * R * u[:, 1] * np.sin(q["phi"] - alpha) * np.sin(q["phi"] - q["theta"])
    e2 = _fd(lambda x: geo.line_errors(x, P2, P1)["e"] ** 2, sp, sm) / 2
    _assert_close(ee, e2, "e e_dot")
    dd = q["p"] * R * u[:, 1]
    d2 = _fd(lambda x: geo.line_errors(x, P2, P1)["d"] ** 2, sp, sm) / 2
    _assert_close(dd, d2, "d d_dot")
    # p = r cos(theta - alpha) - L cos(phi - alpha) = -d cos(chi - alpha)
    np.testing.assert_allclose(q["p"], -q["d"] * np.cos(q["chi"] - alpha), atol=1e-12)


def test_line_quantities_by_hand():
    # A at (2, -1), line from the origin to (4, 0): right of the line by 1 m
    s = np.array([2.0, -1.0, np.pi / 2, np.pi / 2, 0, 0, 0, 0])
    q = geo.line_errors(s, (4.0, 0.0))
    assert q["n"] == pytest.approx(1.0)
    assert q["e"] == pytest.approx(1.0)
    assert q["d"] == pytest.approx(np.hypot(2.0, 1.0))
    assert q["phi"] == pytest.approx(0.0)
    assert q["r"] == pytest.approx(np.hypot(2.0, 1.0))
    # heading north, the second point is to the front-right: p = -d cos(chi - alpha) < 0
    assert q["p"] == pytest.approx(-1.0)
    sf = geo.segment_frame_k(2.0, -1.0, 0.0, 0.0, 4.0, 0.0)
    assert sf[0] == pytest.approx(-2.0) and sf[1] == pytest.approx(-1.0)
    assert sf[3] == pytest.approx(4.0)


def test_polar_quantities_by_hand():
    s = np.array([3.0, 4.0, np.pi, np.pi / 2, 0, 0, 0, 0])
    q = geo.polar_errors(s)
    assert q["e"] == pytest.approx(5.0)
    assert q["theta"] == pytest.approx(np.arctan2(4, 3))
    assert q["psi"] == pytest.approx(geo.wrap_k(np.arctan2(4, 3) - np.pi))
    # at the goal psi is defined as 0
    assert geo.polar_errors(np.zeros(8))["psi"] == 0.0


def test_wrap():
    a = np.linspace(-20, 20, 1001)
    w = geo.wrap_k(a)
    assert np.all((w >= -np.pi) & (w < np.pi))
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
