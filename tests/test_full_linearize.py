"""linearize_full: symbolic Jacobians against finite differences of the generated
kernels, names, and the errors away from a steady motion."""

import numpy as np
import pytest

from gyrover.full.derivation import Q_NAMES, U_NAMES
from gyrover.full.linearize import SteadyMotionError, linearize_full, operating_point
from gyrover.full.model import accelerations
from gyrover.full.params import FullParams


def _fd(p, x, keep, locked, eps=1e-6):
    q0 = np.array([x[n] for n in Q_NAMES])
    u0 = np.array([x[n] for n in U_NAMES])
    tau0 = np.zeros(3)
    k = len(keep)

    def acc(q, u, tau):
        return accelerations(p, q, u, tau, tilt_locked=locked)[keep]

    A = np.zeros((2 * k, 2 * k))
    A[:k, k:] = np.eye(k)
    for c, j in enumerate(keep):
        for arr, col in ((0, c), (1, k + c)):
            dp = np.zeros(6)
            dp[j] = eps
            if arr == 0:
                d = acc(q0 + dp, u0, tau0) - acc(q0 - dp, u0, tau0)
            else:
                d = acc(q0, u0 + dp, tau0) - acc(q0, u0 - dp, tau0)
            A[k:, col] = d / (2 * eps)
    B = np.zeros((2 * k, 3))
    for i in range(3):
        dt = np.zeros(3)
        dt[i] = eps
        B[k:, i] = (acc(q0, u0, dt) - acc(q0, u0, -dt)) / (2 * eps)
    return A, B


@pytest.mark.parametrize("point, locked", [
    ({}, False),
    ({"gamma_dot": 6.0, "beta_a": 0.3}, False),
    ({"gamma_dot": -4.0}, True),
])
def test_jacobians_match_finite_differences(point, locked):
    p = FullParams(tilt_locked=locked)
    sys = linearize_full(p, point)
    x = operating_point(p, point)
    keep = [i for i, n in enumerate(Q_NAMES) if not (locked and n == "beta_a")]
    A, B = _fd(p, x, keep, locked)
    scale = np.abs(sys.A).max()
    assert np.allclose(sys.A, A, atol=1e-6 * scale, rtol=1e-6)
    assert np.allclose(sys.B, B, atol=1e-6 * np.abs(B).max(), rtol=1e-6)


def test_names():
    sys = linearize_full(FullParams(), inputs=("tau_t",))
    assert sys.state_labels == [*Q_NAMES, *U_NAMES]
    assert sys.input_labels == ["tau_t"]
    assert sys.output_labels == sys.state_labels
    locked = linearize_full(FullParams(tilt_locked=True))
    assert "beta_a" not in locked.state_labels and "beta_a_dot" not in locked.state_labels


@pytest.mark.parametrize("point, match", [
    ({"beta_dot": 0.1}, "beta_dot"),
    ({"beta": 1.4}, "beta_ddot"),  # leaning at rest: it falls
    ({"theta": 0.3}, "theta_ddot"),  # pendulum held aside: it swings
    ({"beta": 4.0}, r"\(0, pi\)"),
    ({"bogus": 1.0}, "unknown state"),
    ({"beta": float("nan")}, "finite"),
])
def test_not_a_steady_motion(point, match):
    with pytest.raises(SteadyMotionError, match=match):
        linearize_full(FullParams(), point)


def test_bad_lock_and_input():
    with pytest.raises(SteadyMotionError, match="cannot lock"):
        linearize_full(FullParams(), locked=("nope",))
    with pytest.raises(SteadyMotionError, match="unknown input"):
        linearize_full(FullParams(), inputs=("u1",))
