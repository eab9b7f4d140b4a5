"""The LQR balance baseline (controller balance/lqr)."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from gyrover import Params
from gyrover.control import get_controller
from gyrover.control.lqr import LQRGains, lqr_gain_vector
from gyrover.interop.linearize import linearize
from gyrover.scenario import ScenarioError, load_scenario
from gyrover.sim import simulate


def test_gain_is_control_lqr_of_the_linearisation():
    # the design is gyrover.numerics.lqr (fixed-order arithmetic); python-control's
    # (LAPACK, CPU-dependent last bits) agrees to a few hundred ulp of the largest gain
    g = LQRGains(q_beta=50.0, r_u2=2.0, gamma_dot_ref=8.0)
    sys = linearize(beta=math.pi / 2, gamma_dot=8.0)
    K, _, E = control.lqr(sys, np.diag([50.0, 1, 1, 1]), np.diag([1.0, 2.0]))
    v = get_controller("balance", "lqr").gain_vector(g)
    K = np.asarray(K)
    np.testing.assert_allclose(v[8:16], K.ravel(), rtol=1e-10, atol=1e-12 * np.abs(K).max())
    np.testing.assert_array_equal(v[16:], [math.pi / 2, 0.0, 0.0, 8.0])
    assert np.all(np.linalg.eigvals(sys.A - sys.B @ np.asarray(K)).real < 0)
    assert np.all(E.real < 0)


@pytest.mark.parametrize("alpha_dot_ref", [0.0, 0.5])
def test_lqr_regulates_to_its_steady_motion(alpha_dot_ref):
    c = get_controller("balance", "lqr")
    g = LQRGains(alpha_dot_ref=alpha_dot_ref)
    xr = c.gain_vector(g)[16:]
    s0 = np.array([0, 0, 0, xr[0] + 0.1, 0, xr[1] + 0.3, 0.0, xr[3] - 2.0])
    r = simulate(c, s0, plant_params=Params(), gains=g, duration=6.0, control_period=5e-3,
                 engine="numpy")
    assert not r.fell
    f = r.final_state
    assert abs(f["beta"] - xr[0]) < 1e-4
    assert abs(f["alpha_dot"] - xr[1]) < 1e-4
    assert abs(f["gamma_dot"] - xr[3]) < 1e-3
    assert abs(f["beta_dot"]) < 1e-4


def test_design_for_other_params_differs_and_keys_validate():
    a = lqr_gain_vector(LQRGains(), Params())
    b = lqr_gain_vector(LQRGains(), Params(m=9.0))
    assert not np.allclose(a[8:16], b[8:16])
    sc = load_scenario("balance", "lqr", overrides={"q_beta": "20", "gamma_dot_ref": "12"})
    assert sc.gains.q_beta == 20.0
    with pytest.raises(ScenarioError, match="q_beta"):
        load_scenario("balance", "lqr", overrides={"q_beta": "-1"})
    with pytest.raises(ScenarioError):
        load_scenario("balance", "lqr", overrides={"design": "1"})
