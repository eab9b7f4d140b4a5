"""gyrover.iosys: the plant as a control.NonlinearIOSystem, against gyrover's simulator."""

from __future__ import annotations

import control
import numpy as np
import pytest

from gyrover import Params
from gyrover.control import get_controller
from gyrover.interop.iosys import closed_loop, controller_iosys, iosys
from gyrover.model import STATE_NAMES
from gyrover.sim import simulate

S0 = np.array([0.0, 0.0, 0.3, 1.67, 0.0, 0.5, 0.0, 7.76])
IVP = dict(solve_ivp_method="DOP853", solve_ivp_kwargs=dict(rtol=1e-11, atol=1e-12))


def test_names():
    p = iosys()
    assert list(p.state_labels) == list(STATE_NAMES) == list(p.output_labels)
    assert list(p.input_labels) == ["u1", "u2"]
    v = iosys(plant="velocity")
    assert list(v.input_labels) == ["u_alpha", "u_gamma"]
    assert list(v.output_labels) == list(STATE_NAMES)


def test_closed_loop_prop1_equals_gyrover_continuous_simulation():
    c = get_controller("balance", "paper")
    T = np.linspace(0.0, 3.0, 301)
    r = control.input_output_response(closed_loop(c, S0), T, 0, S0, **IVP)
    g = simulate(c, S0, plant_params=Params(), duration=3.0, control_period=0.0)
    np.testing.assert_allclose(r.outputs[:8].T, g.data[:, 1:9], rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.outputs[8:].T, g.data[:, 9:11], rtol=0, atol=1e-7)
    # and the sampled engine (1 ms zero-order hold, RK4) is close to it
    gs = simulate(c, S0, plant_params=Params(), duration=3.0, control_period=1e-3)
    assert np.abs(r.outputs[3] - gs["beta"]).max() < 1e-3


def test_open_loop_torque_input():
    # constant torques through input_output_response against RK4 on the simulator's kernels
    from gyrover.model import torque_model

    T = np.linspace(0.0, 1.0, 11)
    u = np.array([0.05, 0.1])
    r = control.input_output_response(iosys(), T, u[:, None] * np.ones_like(T), S0, **IVP)
    pa, s, h = Params().as_array(), S0.copy(), 1e-3
    for _ in range(1000):
        k1 = torque_model(pa, s, u)
        k2 = torque_model(pa, s + h / 2 * k1, u)
        k3 = torque_model(pa, s + h / 2 * k2, u)
        k4 = torque_model(pa, s + h * k3, u)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(r.states[:, -1], s, rtol=0, atol=1e-9)


def test_velocity_plant_feedthrough():
    v = iosys(plant="velocity")
    T = np.linspace(0, 0.5, 51)
    x0 = S0[[0, 1, 2, 3, 4, 6]]
    from gyrover.control.balance import steady_turn_gamma_dot

    gd = steady_turn_gamma_dot(Params(), S0[3], 0.5)
    r = control.input_output_response(v, T, [0.5, gd], x0, **IVP)
    assert np.allclose(r.outputs[STATE_NAMES.index("alpha_dot")], 0.5)
    assert np.allclose(r.outputs[STATE_NAMES.index("gamma_dot")], gd)
    # steady turn: the lean stays put under the steady-turn commands
    assert np.abs(r.outputs[3] - S0[3]).max() < 1e-9


def test_stateful_law_refused_and_full_robot_not_wired():
    stateful = [c for t in ("position", "line") for c in [get_controller(t, "improved")]
                if c.extra.get("stateful", False)]
    for c in stateful:
        with pytest.raises(ValueError, match="memory"):
            controller_iosys(c, S0)
    with pytest.raises(NotImplementedError):
        iosys("full")
    with pytest.raises(ValueError, match="unknown plant"):
        iosys(plant="thrust")
