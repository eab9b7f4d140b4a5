"""The full robot in the engine (gyrover.full.run.simulate_full): the numpy driver and the
compiled per-run driver give the same bits, with the robot's own recorded signals and
ends of a run (lift-off, slip, tilt range, tilt rate)."""

import numpy as np
import pytest

from gyrover.control import get_controller
from gyrover.full.control import lqr_gain, tracking_schedule
from gyrover.full.params import FullParams
from gyrover.full.robot import OUTPUT_NAMES, build_full_robot, hp_vector, initial_state
from gyrover.full.run import COLUMNS, STATUS, simulate_full

P = FullParams()


def _lqr_batch():
    """Six runs of the standstill LQR, one robot's kernels, per-run hardware vectors: two
    that stand, and one for each way a run of the full robot ends."""
    cases = [  # (params, s8): expected end
        (P, [0, 0, 0, 1.67, 0, 0, 0, 0]),  # running
        (P, [0, 0, 0, 1.52, 0, 0, 0.2, 0.5]),  # running
        (P.replace(mu=0.01), [0, 0, 0, 1.67, 0, 0, 0, 0]),  # slip
        (P.replace(tilt_max=0.02), [0, 0, 0, 1.67, 0, 0, 0, 0]),  # tilt range
        (P, [0, 0, 0, np.pi / 2, 0, 0, 25.0, 0]),  # lift-off
        (P.replace(flywheel_rate=1.0), [0, 0, 0, 1.62, 0, 0, 0, 0]),  # tilt rate
    ]
    hp = np.array([hp_vector(fp, K=lqr_gain(fp)) for fp, _ in cases])
    s0 = np.array([initial_state(fp, np.array(s8, dtype=float)) for fp, s8 in cases])
    pc = np.array([fp.disk_params().as_array() for fp, _ in cases])
    rb = build_full_robot(P, "lqr", K=lqr_gain(P))
    return rb, s0, pc, hp


@pytest.fixture(scope="module")
def lqr_runs():
    rb, s0, pc, hp = _lqr_batch()
    c = get_controller("stand", "lqr")
    return [simulate_full(c, rb, s0, ctrl_params=pc, hw_params=hp, duration=0.3, engine=e)
            for e in ("numpy", "numba")]


def _assert_same(a, b):
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_array_equal(a.final_state, b.final_state)
    np.testing.assert_array_equal(a.t_end, b.t_end)
    np.testing.assert_array_equal(a.n_rows, b.n_rows)
    np.testing.assert_array_equal(a.trajectory, b.trajectory)  # NaN padding included
    for f in ("min_normal_force", "max_friction_use", "max_abs_lean_error"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


def test_numpy_and_compiled_drivers_agree_bit_for_bit(lqr_runs):
    a, b = lqr_runs
    assert a.reason == ["running", "running", "slip", "tilt range", "lift-off", "tilt rate"]
    _assert_same(a, b)


def test_the_robots_ends_and_signals(lqr_runs):
    r = lqr_runs[1]
    assert r.trajectory.shape[2] == len(COLUMNS) and len(OUTPUT_NAMES) == 11
    # slip and lift-off are seen at the first sample (after the on-board loop's hold)
    assert r.t_end[2] == 0.0 and r.t_end[4] == 0.0
    assert r.max_friction_use[2] > 0.01 and r.min_normal_force[4] <= 0
    assert 0 < r.t_end[3] < 0.3 and 0 < r.t_end[5] < 0.3
    assert abs(r.column("beta_a", 3)[-1]) > 0.02  # ended on the sample beyond tilt_max
    assert abs(r.column("beta_a", 3)[-2]) <= 0.02
    # the recorded normal force's minimum is the monitored one (every sample is a row
    # here only at the end: rows every 10 samples, so the row minimum bounds it above)
    assert r.min_normal_force[0] <= r.column("normal_force", 0).min()
    assert r.min_normal_force[0] > 0 and r.max_friction_use[0] < P.mu
    assert set(r.reason) <= set(STATUS)


def test_tracking_loop_numpy_equals_compiled():
    S = tracking_schedule(P)
    rb = build_full_robot(P, "track", schedule=S)
    s0 = initial_state(P, np.array([[0, 0, 0, 1.60, 0, 0, 0, 5.0],
                                    [0, 0, 0, 1.55, 0, 0.2, 0, 3.0]]))
    c = get_controller("stand", "none")
    a, b = (simulate_full(c, rb, s0, ctrl_params=P.disk_params().as_array(), duration=0.1,
                          engine=e) for e in ("numpy", "numba"))
    assert a.reason == ["running", "running"]
    _assert_same(a, b)


def test_bad_input():
    rb = build_full_robot(P, "none")
    c = get_controller("stand", "none")
    with pytest.raises(ValueError, match="shape"):
        simulate_full(c, rb, np.zeros(8), ctrl_params=P.disk_params().as_array(), duration=1)
    with pytest.raises(ValueError, match="> 0"):
        simulate_full(c, rb, initial_state(P, np.array([0, 0, 0, 1.6, 0, 0, 0, 0.0])),
                      ctrl_params=P.disk_params().as_array(), duration=0.0)

