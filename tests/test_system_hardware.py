"""The hardware seam: the simulated robot and the law runner give the offline engine's run."""

import numpy as np
import pytest

from gyrover.scenario import load_scenario
from gyrover.sim import simulate
from gyrover.system.controller import LawRunner
from gyrover.system.hardware import HardwareError, SimulatedRobot


def _offline(sc, duration, engine="numpy"):
    s = sc.sim
    return simulate(sc.controller, sc.s0, plant_params=sc.params, gains=sc.gains, ref=sc.ref,
                    duration=duration, control_period=s.control_period, max_step=s.max_step,
                    beta_min=s.beta_min, record_period=s.control_period, robot=sc.robot,
                    hw_params=None if sc.robot is None else sc.robot.hp, seed=s.seed,
                    engine=engine)


def _live(sc, duration, engine="numpy"):
    hw = SimulatedRobot.from_scenario(sc, engine=engine)
    lr = LawRunner(sc.controller, sc.params.as_array(), sc.controller.gain_vector(sc.gains),
                   sc.ref, engine)
    T = hw.control_period
    rows = []
    n = int(round(duration / T))
    for k in range(n):
        t = k * T
        r = hw.sample(k, t)
        a = hw.actuate(t, sc.controller.plant, lr.step(t, r.estimate))
        rows.append([t, *hw.truth(), *a])
        if not hw.advance(t):
            break
    rows.append([len(rows) * T, *hw.truth(), *a])
    return np.array(rows)


@pytest.mark.parametrize("engine", ["numpy", "numba"])
@pytest.mark.parametrize("task,ctrl,sets", [
    ("balance", "paper", {}),
    ("balance", "improved", {"realism": "paper", "seed": 4}),
    ("position", "improved", {"realism": "paper", "seed": 2}),
])
def test_same_run_as_offline_engine_bit_for_bit(task, ctrl, sets, engine):
    # the engine's own stages, in the rollout's order: every bit must agree, for both
    # engines (their kernels use only gyrover.elementary: docs/numerics.md)
    sc = load_scenario(task, ctrl, overrides=sets)
    off = _offline(sc, 0.4, engine).data
    live = _live(sc, 0.4, engine)
    assert live.shape == off.shape
    assert np.array_equal(live, off)


def test_bad_commands_are_refused():
    sc = load_scenario("balance", "improved")
    hw = SimulatedRobot.from_scenario(sc)
    hw.sample(0, 0.0)
    with pytest.raises(HardwareError):
        hw.actuate(0.0, "jet", np.zeros(2))
    with pytest.raises(HardwareError):
        hw.actuate(0.0, "torque", np.array([np.nan, 0.0]))


def test_camera_loss_means_dead_reckoning():
    # without camera corrections the position estimate drifts from the truth; with them
    # it stays within a few pixels
    sc = load_scenario("balance", "improved", overrides={"realism": "paper", "seed": 1})

    def err(cam):
        hw = SimulatedRobot.from_scenario(sc, engine="numba")
        hw.set_camera(cam)
        lr = LawRunner(sc.controller, sc.params.as_array(),
                       sc.controller.gain_vector(sc.gains), sc.ref, "numba")
        for k in range(10000):
            t = k * 1e-3
            r = hw.sample(k, t)
            hw.actuate(t, "torque", lr.step(t, r.estimate))
            hw.advance(t)
        assert r.camera_ok == cam
        return float(np.hypot(*(r.estimate[:2] - hw.truth()[:2])))

    with_cam, without = err(True), err(False)
    assert with_cam < 0.05 and without > 2 * with_cam, (with_cam, without)


@pytest.mark.parametrize("gap", [0.05, 0.3])
def test_a_sensor_dropout_leaves_the_robot_up(gap):
    """The sensor server's dropout: no samples for ``gap`` seconds, the command held, as
    the live system does (tests/test_system_live.py). The estimator's first update after
    it restarts its filters from the readings (gyrover.hardware.kernels.observe); stepped
    over the gap, the lean estimate was 0.056 rad off after a 0.3 s dropout in the start's
    transient and the robot fell (a 0.05 s dropout 3 s in: 0.005 rad, no fall)."""
    sc = load_scenario("balance", "improved",
                       overrides={"realism": "paper", "seed": 3, "control_period": 0.005})
    hw = SimulatedRobot.from_scenario(sc, engine="numba")
    lr = LawRunner(sc.controller, sc.params.as_array(), sc.controller.gain_vector(sc.gains),
                   sc.ref, "numba")
    T = hw.control_period
    k_gap, n_gap = 100, int(round(gap / T))
    u, lean_err = None, []
    for k in range(1600):  # 8 s; the dropout at 0.5 s, in the start's transient
        t = k * T
        if not k_gap <= k < k_gap + n_gap:
            r = hw.sample(k, t)
            u = lr.step(t, r.estimate)
            if k_gap + n_gap <= k < k_gap + n_gap + 5:
                lean_err.append(abs(r.estimate[3] - hw.truth()[3]))
        hw.actuate(t, "torque", u)
        assert hw.advance(t), f"fell at t = {t:.3f} s (dropout {gap} s at 0.5 s)"
    assert max(lean_err) < 0.03, lean_err
