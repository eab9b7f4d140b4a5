"""The full robot in closed loop: its loop against the disk engine's numpy reference,
the ends of a run (lift-off, slip, tilt range), the standstill LQR and the nonlinear
law, and Kelvin-Tait-Chetaev with the loop closed."""

import numpy as np
import pytest

from gyrover.control import get_controller
from gyrover.full.control import closed_loop_eigenvalues, lqr_gain
from gyrover.full.params import FullParams
from gyrover.full.robot import LQR_STATES, build_full_robot, initial_state
from gyrover.full.run import simulate_full
from gyrover.sim import simulate_batch

P = FullParams()


@pytest.fixture(scope="module")
def K():
    return lqr_gain(P)


def _stand(fp, K, beta0, duration, onboard="lqr", **kw):
    rb = build_full_robot(fp, onboard, K=K)
    s0 = initial_state(fp, np.array([0, 0, 0, beta0, 0, 0, 0, 0.0]))
    return simulate_full(get_controller("stand", onboard if onboard != "none" else "none"),
                         rb, s0, ctrl_params=fp.disk_params().as_array(), duration=duration,
                         **kw)


def test_loop_matches_the_numpy_engine(K):
    rb = build_full_robot(P, "lqr", K=K)
    s0 = initial_state(P, np.array([[0, 0, 0, 1.62, 0, 0.1, 0, 0.0],
                                    [0, 0, 0, 1.52, 0, 0.0, 0.2, 0.5]]))
    c = get_controller("stand", "lqr")
    mine = simulate_full(c, rb, s0, ctrl_params=P.disk_params().as_array(), duration=0.05,
                         record_period=None)
    ref = simulate_batch(c, s0, engine="numpy", plant_params=P.disk_params().as_array(),
                         robot=rb, duration=0.05, control_period=1e-3, max_step=2.5e-4)
    assert not mine.ended_early.any() and not ref.fell.any()
    assert np.allclose(mine.final_state, ref.final_state, rtol=1e-10, atol=1e-10)


def test_full_robot_runs_on_the_disk_engines_numba_engine(K):
    # the full robot is a gyrover.sim.Robot: the compiled batch engine runs it, bit for
    # bit as the full robot's own loop (which adds the records and the contact ends)
    rb = build_full_robot(P, "lqr", K=K)
    s0 = initial_state(P, np.array([[0, 0, 0, 1.62, 0, 0.1, 0, 0.0],
                                    [0, 0, 0, 1.52, 0, 0.0, 0.2, 0.5]]))
    c = get_controller("stand", "lqr")
    ref = simulate_batch(c, s0, engine="numba", plant_params=P.disk_params().as_array(),
                         robot=rb, duration=2.0, control_period=1e-3, max_step=2.5e-4)
    mine = simulate_full(c, rb, s0, ctrl_params=P.disk_params().as_array(), duration=2.0,
                         record_period=None)
    assert np.array_equal(mine.final_state, ref.final_state)


def test_lqr_closed_loop_is_stable(K):
    ev = closed_loop_eigenvalues(P, K)
    # one eigenvalue stays at 0: the vertical angular momentum, which no internal torque
    # changes (a conserved quantity, not a mode the loop could move)
    ev = ev[np.abs(ev) > 1e-9]
    assert ev.real.max() < -0.5


def test_lqr_stands_and_settles(K):
    r = _stand(P, K, 1.67, 15.0)
    assert r.reason == ["running"]
    t, b = r.column("t"), r.column("beta")
    assert np.abs(b[t > 10] - np.pi / 2).max() < 0.01
    assert r.min_normal_force[0] > 0 and r.max_friction_use[0] < P.mu


def test_without_flywheel_spin_the_tilt_is_only_a_reaction_actuator():
    # with h ~ 0 the linear loop is still stable (the tilt motor's reaction on the lean,
    # like a reaction wheel), but the gimbal runs into its range: the linearisation does
    # not see the stop, the simulation does
    fp = P.replace(flywheel_rate=1.0)
    K = lqr_gain(fp)
    ev = closed_loop_eigenvalues(fp, K)
    assert ev[np.abs(ev) > 1e-9].real.max() < 0
    r = _stand(fp, K, 1.62, 5.0)
    assert r.reason[0] in ("tilt range", "tilt rate")


def test_nonlinear_law_stands(K):
    r = _stand(P, K, 1.67, 10.0, onboard="nonlinear")
    assert r.reason == ["running"]
    assert abs(r.final_state[0, 3] - np.pi / 2) < 0.01


def test_passive_robot_does_not_stand():
    # no motor at all: the free gimbal takes the gyroscopic torque and spins up (the
    # tilt axis is the lean axis at the upright), so nothing holds the lean
    r = _stand(P, None, 1.62, 5.0, onboard="none")
    assert r.reason[0] in ("fell", "tilt rate", "tilt range")
    locked = _stand(P.replace(tilt_locked=True), None, 1.62, 5.0, onboard="none")
    assert locked.reason == ["running"]  # locked tilt: gyroscopically stable, h^2 > m g R A'
    assert np.abs(locked.column("beta") - np.pi / 2).max() < 0.2


def test_slip_ends_a_run(K):
    r = _stand(P.replace(mu=0.01), K, 1.67, 2.0)
    assert r.reason == ["slip"]
    assert r.max_friction_use[0] > 0.01


def test_tilt_range_ends_a_run(K):
    r = _stand(P.replace(tilt_max=0.02), K, 1.67, 2.0)
    assert r.reason == ["tilt range"]


def test_lift_off_ends_a_run(K):
    # a violent lean rate throws the light robot off the ground
    rb = build_full_robot(P, "lqr", K=K)
    s0 = initial_state(P, np.array([0, 0, 0, np.pi / 2, 0, 0, 25.0, 0.0]))
    r = simulate_full(get_controller("stand", "lqr"), rb, s0,
                      ctrl_params=P.disk_params().as_array(), duration=1.0)
    assert r.reason == ["lift-off"]
    assert r.min_normal_force[0] <= 0


def test_closed_loop_survives_yaw_friction(K):
    # Kelvin-Tait-Chetaev: yaw friction destroys the passive gyroscopic stability
    # (tests/test_full_verification.py). The frictionless design lets the conserved
    # vertical momentum end in the flywheel's tilt (no beta_a term in K): with friction
    # the tilted-gimbal upright stays an equilibrium (eigenvalue 0) and nothing grows
    # (the design before, on the solver's rounding in that direction, left a mode growing
    # at 2.5e-4 1/s). An LQR designed with the friction in the model centres the tilt too
    fp = P.replace(c_yaw=0.05)
    assert np.all(K[:, LQR_STATES.index("beta_a")] == 0.0)
    ev0 = np.sort(closed_loop_eigenvalues(fp, K).real)
    assert abs(ev0[-1]) < 1e-12 and ev0[-2] < -0.5
    Kf = lqr_gain(fp)
    ev = closed_loop_eigenvalues(fp, Kf)
    assert ev.real.max() < -1e-3
    r = _stand(fp, Kf, 1.67, 10.0)
    assert r.reason == ["running"]
    assert abs(r.final_state[0, 3] - np.pi / 2) < 0.01


def test_tracking_loop_balances_while_rolling():
    # the gain-scheduled balance-and-steer loop with zero commands: from rolling at
    # 5 rad/s, leaning, it stays up and brings the wheel to rest at the slew limit
    from gyrover.full.control import tracking_schedule

    S = tracking_schedule(P)
    c = get_controller("stand", "none")  # zero commands: the track loop reads zero rates
    rb = build_full_robot(P, "track", kind=c.plant, schedule=S)
    s0 = initial_state(P, np.array([0, 0, 0, 1.60, 0, 0, 0, 5.0]))
    r = simulate_full(c, rb, s0,
                      ctrl_params=P.disk_params().as_array(), duration=5.0)
    assert r.reason == ["running"]
    t, gd = r.column("t"), r.column("gamma_dot")
    assert abs(gd[-1]) < 0.05
    assert abs(r.final_state[0, 3] - np.pi / 2) < 0.01
    # the wheel slows no faster than the 3 rad/s^2 slew (plus the loop's lag)
    assert gd[np.searchsorted(t, 1.0)] > 5.0 - 3.0 * 1.0 - 0.3


# ------------------------------------------------------------ the model-following loop
def test_reference_disk_lean_step_against_eq1_lean_row():
    # the velocity-command reference disk (eq. 18) stepped by its RK4 over 2 s at held
    # rates equals eq. (1)'s lean row (gyrover.model.accelerations_k: mass and nonlinear
    # terms, another code path) integrated by scipy at rtol 1e-12, with those rates held
    from scipy.integrate import solve_ivp

    from gyrover.full.robot import H_PERIOD, _disk_lean_rk4, hp_vector
    from gyrover.model import accelerations_k

    hp = hp_vector(P)
    pc = P.disk_params().as_array()
    ad, gd, dt = 0.7, 6.0, hp[H_PERIOD]

    def f(t, y):
        return [y[1], accelerations_k(pc, y[0], ad, y[1], gd, 0.0, 0.0)[1]]

    ref = solve_ivp(f, (0.0, 2.0), [1.45, 0.3], rtol=1e-12, atol=1e-12).y[:, -1]
    b, bd = 1.45, 0.3
    for _ in range(round(2.0 / dt)):
        b, bd = _disk_lean_rk4(hp, b, bd, ad, gd, dt)
    assert abs(b - ref[0]) < 1e-9 and abs(bd - ref[1]) < 1e-9


def test_reference_disk_torque_step_against_solve_ivp():
    # the torque-driven reference disk (eq. 1 in beta and the three rates) stepped by its
    # RK4 under held torques equals scipy's integration of gyrover.model.accelerations_k
    from scipy.integrate import solve_ivp

    from gyrover.full.robot import H_PERIOD, _disk_rk4, hp_vector
    from gyrover.model import accelerations_k

    hp = hp_vector(P)
    pc = P.disk_params().as_array()
    u1, u2, dt = 0.01, 0.05, hp[H_PERIOD]

    def f(t, y):
        b, ad, bd, gd = y
        a, bb, g = accelerations_k(pc, b, ad, bd, gd, u1, u2)
        return [bd, a, bb, g]

    y0 = [1.55, 0.2, 0.0, 8.0]  # rolling, leaning: a gyroscopic wobble, no fall
    ref = solve_ivp(f, (0.0, 1.0), y0, rtol=1e-12, atol=1e-12).y[:, -1]
    y = tuple(y0)
    for _ in range(round(1.0 / dt)):
        y = _disk_rk4(hp, y[0], y[1], y[2], y[3], u1, u2, dt)
    assert np.allclose(y, ref, rtol=0, atol=1e-9)


def test_model_loop_matches_the_numpy_engine():
    # the model-following kernels run alike in numpy (per-run arrays) and under numba
    from gyrover.full.control import tracking_schedule

    S = tracking_schedule(P)
    rb = build_full_robot(P, "model", kind="velocity", schedule=S)
    s0 = initial_state(P, np.array([[3.0, 4.0, 0, np.pi / 2, 0, 0, 0, 0.0],
                                    [0, -0.3, 0, 1.55, 0, 0.2, 0.1, 4.0]]))
    c = get_controller("position", "improved")
    kw = dict(ctrl_params=P.disk_params().as_array(), gains=c.gain_vector(), ref=[0.0, 0.0],
              duration=0.02)
    mine = simulate_full(c, rb, s0, record_period=None, **kw)
    ref = simulate_batch(c, s0, engine="numpy", plant_params=kw.pop("ctrl_params"), robot=rb,
                         control_period=1e-3, max_step=2.5e-4, **kw)
    assert not mine.ended_early.any() and not ref.fell.any()
    assert np.allclose(mine.final_state, ref.final_state, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("task, law, duration", [
    ("position", "improved", 15.0),
    ("line", "improved", 15.0),
])
def test_model_loop_tracking_laws_reach_their_goals(task, law, duration):
    # the paper's starts (the tasks' defaults), ideal sensing, the default inner loop
    # (model following): the improved laws reach their goals on the full robot
    from gyrover.full.run import load_full_scenario, run_full

    sc = load_full_scenario(task, law, overrides={"duration": duration})
    assert sc.full.onboard == "model"
    s = run_full(sc).summary
    assert s["end_reason"] == "running"
    assert s["time_to_goal"] is not None and s["time_to_goal"] < duration
    assert s["max_abs_tilt"] < P.tilt_max and s["min_normal_force"] > 0


def test_model_loop_prop1_balances_the_full_robot():
    # Prop. 1 from the paper's balance start (lean 0.1 rad, steady turn): the reference
    # disk settles upright as on the disk, and the robot's own lean ends within the
    # balance task's tolerance (the vertical angular momentum of the start, conserved,
    # stays in a residual yaw and the flywheel's tilt)
    from gyrover.full.robot import S_BM
    from gyrover.full.run import load_full_scenario, run_full
    from gyrover.tasks.base import LEAN_TOLERANCE

    sc = load_full_scenario("balance", "paper", overrides={"duration": 15.0})
    assert sc.full.onboard == "model-torque"
    out = run_full(sc)
    assert out.summary["end_reason"] == "running"
    assert abs(out.summary["final_lean_error"]) < LEAN_TOLERANCE
    assert abs(out.result.final_state[0, S_BM] - np.pi / 2) < 1e-4


def test_track_loop_misses_the_goal_that_model_following_reaches():
    # the finding behind model following: a law that sees the flywheel robot's own lean
    # (inner_loop = track) answers a lean about three times what its disk model predicts
    # for the turn, and does not reach the goal that model following reaches in 15 s
    from gyrover.full.run import load_full_scenario, run_full

    s = run_full(load_full_scenario("position", "improved",
                                    overrides={"duration": 15.0, "inner_loop": "track"})).summary
    assert s["end_reason"] == "running" and s["time_to_goal"] is None
