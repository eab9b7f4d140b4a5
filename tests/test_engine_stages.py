"""The loop's stages for one run (gyrover.engine.stages), sequenced by hand in the
rollout's order, give gyrover.engine.simulate's trajectory bit for bit, for both engines."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrover import Params
from gyrover._rng import seed_for
from gyrover.control import get_controller
from gyrover.control.balance import steady_turn_gamma_dot
from gyrover.engine import simulate
from gyrover.engine.spec import R_DURATION, R_FELL
from gyrover.engine.stages import ControlStages, PlantStages
from gyrover.hardware import build_robot
from gyrover.hardware.settings import Realism

P = Params()


def _by_hand(c, robot, s0, gains, ref, n, engine, seed=3, beta_min=0.8):
    plant = PlantStages(robot, beta_min=beta_min, engine=engine)
    law = ControlStages(c, engine)
    s = robot.initial_state(s0)
    pp, hp, g = P.as_array(), np.array(robot.hp, dtype=float), c.gain_vector(gains)
    em, sh, cs, u = np.zeros(robot.n_em), np.zeros(8), np.zeros(c.n_memory), np.zeros(2)
    rows, status = [], R_DURATION
    for k in range(n):
        t = k * 1e-3
        plant.observe(t, k, s, hp, seed_for(seed, 0), em, sh)
        law.control(t, k == 0, sh, P.as_array(), g, ref, cs, u)
        plant.hold(t, s, u, hp)
        rows.append([t, *s[:8], *u])
        sn = s.copy()
        status = plant.advance(t, sn, u, pp, hp)
        if status != R_DURATION:
            break
        s = sn
    rows.append([len(rows) * 1e-3, *s[:8], *u])
    return np.array(rows), status


@pytest.mark.parametrize("engine", ["numpy", "numba"])
@pytest.mark.parametrize("task,kind,beta0", [("balance", "torque", 1.45),
                                             ("position", "velocity", math.pi / 2),
                                             ("balance", "torque", 0.95)])  # falls
def test_stages_by_hand_equal_simulate_bit_for_bit(engine, task, kind, beta0):
    c = get_controller(task, "improved")
    robot = build_robot(kind, Realism.preset("paper"), P)
    s0 = np.zeros(8)
    s0[3], s0[5] = beta0, 0.3
    s0[7] = steady_turn_gamma_dot(P, beta0, 0.3) if task == "balance" else 0.0
    s0[:2] = (0.0, 0.0) if task == "balance" else (1.0, 0.5)
    ref = np.zeros(1) if task == "balance" else np.array([0.0, 0.0])
    gains = c.gains()
    mine, status = _by_hand(c, robot, s0, gains, ref, 300, engine)
    off = simulate(c, s0, plant_params=P, gains=gains, ref=ref, robot=robot, hw_params=robot.hp,
                   seed=3, duration=0.3, record_period=1e-3, beta_min=0.8, engine=engine)
    assert (status == R_FELL) == (off.reason == "fell")
    if beta0 == 0.95:
        assert status == R_FELL  # the end check is exercised
    assert np.array_equal(mine, off.data)


def test_bad_arguments_are_refused():
    robot = build_robot("torque", Realism.preset("paper"), P)
    with pytest.raises(ValueError, match="engine"):
        PlantStages(robot, engine="cuda")
    with pytest.raises(ValueError, match="engine"):
        ControlStages(get_controller("balance", "paper"), engine="fortran")
    for bad in (0.0, -1e-3, math.nan, math.inf):
        with pytest.raises(ValueError, match="control_period"):
            PlantStages(robot, control_period=bad)


@pytest.mark.parametrize("engine,duration,lean,tilt,expect", [
    ("numba", 0.35, -0.6, -1.0, "tilt range"),  # ends at 0.329 s
    ("numba", 0.05, 0.5, 0.0, "tilt rate"),  # at 5 ms
    ("numpy", 0.03, 0.5, 0.0, "tilt rate"),
    ("numpy", 0.03, 0.2, 0.0, "running"),
])
def test_the_full_robots_end_check_by_hand_equals_its_rollout(engine, duration, lean, tilt,
                                                              expect):
    """PlantStages.check, called after the hold as the rollout does, ends a run of the full
    robot (stand/lqr: the on-board LQR balances, the law's command is zero) at the sample
    and with the reason of gyrover.full's rollout, its state bit for bit."""
    from gyrover.full.robot import S_BA, build_full_robot
    from gyrover.full.run import load_full_scenario, simulate_full

    sc = load_full_scenario("stand", "lqr")
    f = sc.full
    rb = build_full_robot(f.params, f.onboard, kind="torque", K=f.K, period=1e-3)
    s0 = sc.s0.copy()
    s0[3], s0[S_BA] = math.pi / 2 + lean, tilt
    ref = simulate_full(sc.controller, rb, s0, ctrl_params=sc.params.as_array(),
                        duration=duration, max_step=2.5e-4, record_period=None, engine=engine)
    assert ref.reason == [expect]
    plant = PlantStages(rb, max_step=2.5e-4, engine=engine)
    pp, hp = sc.params.as_array(), np.array(rb.hp)
    s, em, sh, u = s0.copy(), np.zeros(rb.n_em), np.zeros(8), np.zeros(2)
    code, t = R_DURATION, 0.0
    for k in range(round(duration / 1e-3)):
        t = k * 1e-3
        plant.observe(t, k, s, hp, np.uint64(0), em, sh)
        plant.hold(t, s, u, hp)
        code = plant.check(t, s, u, pp, hp)
        if code:
            break
        sn = s.copy()
        code = plant.advance(t, sn, u, pp, hp)
        if code:
            break
        s = sn
    else:
        t = duration
    assert (plant.reasons[code] if code else "running") == expect
    assert t == ref.t_end[0]
    np.testing.assert_array_equal(s, ref.final_state[0])
