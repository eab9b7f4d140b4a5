"""gyrover.linearize: Jacobians from the Kane derivation against finite differences of the
simulator's kernels; the known physics of the free rolling disk."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

import gyrover
from gyrover import Params
from gyrover.interop.linearize import (
    ANGLE_STATES,
    REDUCED_STATES,
    SteadyMotionError,
    jacobians,
    linearize,
    steady_beta,
)
from gyrover.model import STATE_NAMES, torque_model, velocity_model

THICK = Params(m=5.0, R=0.2, Ix=0.08, Iz=0.07)  # not a thin disk: general I_z
IDX = {n: i for i, n in enumerate(STATE_NAMES)}


def _fd(f, x0: np.ndarray, h: float = 1e-6) -> np.ndarray:
    cols = []
    for j in range(x0.size):
        e = np.zeros_like(x0)
        e[j] = h * max(1.0, abs(x0[j]))
        cols.append((f(x0 + e) - f(x0 - e)) / (2 * e[j]))
    return np.column_stack(cols)


OPS = [  # (params, beta, alpha_dot, gamma_dot): straight rolling and steady turns
    (Params(), math.pi / 2, 0.0, 10.0),
    (Params(), None, 0.5, 10.0),
    (Params(), None, -1.2, 6.0),
    (THICK, math.pi / 2, 0.0, 3.0),
    (THICK, None, 0.8, -12.0),
]


@pytest.mark.parametrize("op", OPS)
@pytest.mark.parametrize("states", ["reduced", "angles"])
def test_torque_jacobians_match_finite_differences(op, states):
    p, b, ad, gd = op
    sys = linearize(beta=b, alpha_dot=ad, gamma_dot=gd, params=p, states=states)
    names = REDUCED_STATES if states == "reduced" else ANGLE_STATES
    assert list(sys.state_labels) == list(names) == list(sys.output_labels)
    assert list(sys.input_labels) == ["u1", "u2"]
    o = sys.operating_point
    s_op = np.zeros(8)
    s_op[[3, 5, 7]] = o["beta"], o["alpha_dot"], o["gamma_dot"]
    cols = [IDX[n] for n in names]
    pa = p.as_array()

    def fx(xv):
        s = s_op.copy()
        s[cols] = xv
        return torque_model(pa, s, np.zeros(2))[cols]

    def fu(uv):
        return torque_model(pa, s_op, uv)[cols]

    A_fd, B_fd = _fd(fx, s_op[cols]), _fd(fu, np.zeros(2))
    scale = max(1.0, np.abs(A_fd).max())
    np.testing.assert_allclose(sys.A, A_fd, atol=2e-7 * scale)
    np.testing.assert_allclose(sys.B, B_fd, atol=2e-7 * max(1.0, np.abs(B_fd).max()))
    # it is an equilibrium of the reduced dynamics
    assert np.abs(fx(s_op[cols])[[names.index("alpha_dot"), names.index("beta_dot"),
                                  names.index("gamma_dot")]]).max() < 1e-9


def test_jacobians_off_equilibrium_match_finite_differences():
    # the formula M^-1 (dF/dz - dM/dz q_ddot) with q_ddot != 0 (torques, lean rate)
    p = THICK
    z0 = np.array([1.2, 0.7, -0.4, 5.0, 0.3, -0.2])  # beta, ad, bd, gd, u1, u2
    J, qdd = jacobians(p, z0[0], z0[1], z0[3], beta_dot=z0[2], u1=z0[4], u2=z0[5])

    def f(z):
        s = np.zeros(8)
        s[[3, 5, 6, 7]] = z[:4]
        return torque_model(p.as_array(), s, z[4:])[[5, 6, 7]]

    np.testing.assert_allclose(qdd, f(z0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(J, _fd(f, z0), atol=1e-6)


@pytest.mark.parametrize("op", OPS[:3])
def test_velocity_plant_matches_finite_differences(op):
    p, b, ad, gd = op
    sys = linearize(beta=b, alpha_dot=ad, gamma_dot=gd, params=p, plant="velocity",
                    states="angles")
    assert list(sys.input_labels) == ["u_alpha", "u_gamma"]
    o = sys.operating_point
    s_op = np.zeros(8)
    s_op[[3, 5, 7]] = o["beta"], o["alpha_dot"], o["gamma_dot"]
    u_op = np.array([o["alpha_dot"], o["gamma_dot"]])
    cols = [IDX[n] for n in ("alpha", "beta", "gamma", "beta_dot")]

    def fx(xv):
        s = s_op.copy()
        s[cols] = xv
        return velocity_model(p.as_array(), s, u_op)[cols]

    def fu(uv):
        return velocity_model(p.as_array(), s_op, uv)[cols]

    np.testing.assert_allclose(sys.A, _fd(fx, s_op[cols]), atol=1e-6)
    np.testing.assert_allclose(sys.B, _fd(fu, u_op), atol=1e-6)


@pytest.mark.parametrize("iz_over_ix", [0.5, 1.0, 2.0, 4.0])
def test_free_disk_upright_stable_exactly_above_critical_speed(iz_over_ix):
    # gamma_dot^2 > m g R Ix / (Iz (Iz + m R^2)): closed form, independent of the code
    m, R, Ix = 7.0, 0.17, 7.0 * 0.17**2 / 4
    p = Params(m=m, R=R, Ix=Ix, Iz=iz_over_ix * Ix)
    crit = math.sqrt(m * p.g * R * Ix / (p.Iz * (p.Iz + m * R * R)))
    for f in (0.9, 0.99, 1.01, 1.1, 3.0):
        gd = f * crit
        ev = np.linalg.eigvals(linearize(beta=math.pi / 2, gamma_dot=gd, params=p).A)
        growth = ev.real.max()
        lam2 = p.Gm - p.Jm * p.Iz * gd * gd / p.Ix  # the lean pair: lambda^2
        if f < 1:
            assert growth > 0.0
            assert growth == pytest.approx(math.sqrt(lam2), rel=1e-9)
        else:  # marginally stable: oscillation at sqrt(-lambda^2), nothing grows
            assert abs(growth) < 1e-9
            assert np.abs(ev.imag).max() == pytest.approx(math.sqrt(-lam2), rel=1e-9)


def test_thin_uniform_disk_critical_speed_is_g_over_3R():
    p = Params()  # Ix = m R^2 / 4, Iz = 2 Ix
    crit2 = p.g / (3 * p.R)
    for gd2, unstable in ((0.98 * crit2, True), (1.02 * crit2, False)):
        ev = np.linalg.eigvals(linearize(beta=math.pi / 2, gamma_dot=math.sqrt(gd2)).A)
        assert bool(ev.real.max() > 1e-6) == unstable


def test_lean_not_controllable_through_u1_at_rest():
    def lean_reachable(gd: float, inputs=slice(0, 1)) -> bool:
        sys = linearize(beta=math.pi / 2, gamma_dot=gd)
        Wc = control.ctrb(sys.A, sys.B[:, inputs])
        lean = np.eye(4)[REDUCED_STATES.index("beta")]
        # lean direction inside the controllable subspace (range of Wc)?
        coef, *_ = np.linalg.lstsq(Wc, lean, rcond=None)
        return np.linalg.norm(Wc @ coef - lean) < 1e-9

    assert not lean_reachable(0.0)
    assert lean_reachable(5.0)
    assert not lean_reachable(0.0, slice(0, 2))  # nor through both torques, linearly
    sys0 = linearize(beta=math.pi / 2, gamma_dot=0.0)
    assert np.linalg.matrix_rank(control.ctrb(sys0.A, sys0.B[:, :1])) < 4


def test_steady_beta_solves_the_steady_turn_relation():
    p = Params()
    b = steady_beta(p, 0.5, 10.0)
    assert 0 < b < math.pi and abs(b - math.pi / 2) < 0.5
    res = p.Gm * math.cos(b) + p.Im * math.cos(b) * math.sin(b) * 0.25 \
        + p.Jm * math.sin(b) * 0.5 * 10.0
    assert abs(res) < 1e-12


def test_not_steady_and_bad_values_raise_clear_errors():
    with pytest.raises(SteadyMotionError, match="not a steady motion"):
        linearize(beta=1.5, alpha_dot=0.0, gamma_dot=10.0)
    with pytest.raises(SteadyMotionError, match="steady turn .* has gamma_dot"):
        linearize(beta=1.5, alpha_dot=0.5, gamma_dot=10.0)
    with pytest.raises(SteadyMotionError, match="finite"):
        linearize(beta=math.pi / 2, gamma_dot=float("nan"))
    with pytest.raises(SteadyMotionError, match="number"):
        linearize(beta="up", gamma_dot=1.0)
    with pytest.raises(SteadyMotionError, match=r"\(0, pi\)"):
        linearize(beta=4.0, gamma_dot=1.0)
    with pytest.raises(SteadyMotionError):
        linearize(beta=1.4, alpha_dot=0.0)  # no steady turn with alpha_dot = 0, beta != pi/2
    with pytest.raises(ValueError, match="unknown robot"):
        linearize("tricycle", beta=math.pi / 2, gamma_dot=1.0)
    assert issubclass(SteadyMotionError, ValueError)


def test_one_function_for_both_robots():
    from gyrover.full.linearize import linearize_full

    full = gyrover.linearize("full", beta=math.pi / 2, gamma_dot=10.0)
    ref = linearize_full(None, {"beta": math.pi / 2, "gamma_dot": 10.0})
    assert isinstance(full, control.StateSpace)
    np.testing.assert_array_equal(full.A, ref.A)
    np.testing.assert_array_equal(full.B, ref.B)
    assert full.state_labels == ref.state_labels
    with pytest.raises(ValueError, match="plant='torque'"):
        gyrover.linearize("full", beta=math.pi / 2, gamma_dot=10.0, plant="velocity")


def test_top_level_names():
    assert gyrover.linearize is linearize
    assert callable(gyrover.iosys)
