"""Goal reach of the improved laws on the full robot through the model-following loop:
the loop's reference shaping (curvature hold, yaw limit from the tilt torque) against
closed forms, and starts and settings beyond the paper's that today's loop
(``curvature_hold = 0``, ``yaw_tilt_share = 1``) misses and the shaped loop reaches
(the map: ``python -m gyrover.full.compare --reach``, docs/full-robot.md)."""

import numpy as np
import pytest

from gyrover.full.params import FullParams
from gyrover.full.robot import (
    N_STATE,
    PATH_SCALE_EPS,
    S_AREF,
    S_GREF,
    _path_scale,
    _slew_path,
    hp_vector,
    yaw_limit_k,
)
from gyrover.full.run import load_full_scenario, run_full

P = FullParams()
#: today's loop (before the reference shaping)
OLD = {"curvature_hold": 0.0, "yaw_tilt_share": 1.0}


def test_shaping_is_on_by_default():
    assert P.curvature_hold == 1.0 and P.yaw_tilt_share == 0.6


@pytest.mark.parametrize("c", [0.0, 0.5, 1.0])
def test_path_scale_closed_form(c):
    hp = hp_vector(P.replace(curvature_hold=c))
    ad = np.array([2.0, -2.0, 0.3, 0.0, -0.5])
    a = np.array([0.5, -0.5, 0.3, 0.01, 0.4])
    r = np.minimum((np.abs(a) + PATH_SCALE_EPS) / (np.abs(ad) + PATH_SCALE_EPS), 1.0)
    got = _path_scale(ad, a, hp)
    assert np.allclose(got, 1.0 - c * (1.0 - r), rtol=0, atol=1e-15)
    if c == 0.0:
        assert np.all(got == 1.0)  # today's loop, bit for bit


def test_slew_path_keeps_the_commanded_curvature():
    # a held command (2 rad/s of yaw at 6 rad/s of wheel rate) beyond the yaw limit
    # (0.5): after the slews the references settle at the limit and at the wheel rate
    # whose path curvature alpha_dot / (R gamma_dot) is the command's (up to eps)
    fp = P.replace(curvature_hold=1.0)
    hp = hp_vector(fp)
    s = np.zeros(N_STATE)
    s[S_GREF] = 6.0
    for _ in range(5000):
        _slew_path(s, 2.0, 6.0, hp)
    assert s[S_AREF] == fp.yaw_rate_max
    want = 6.0 * (0.5 + PATH_SCALE_EPS) / (2.0 + PATH_SCALE_EPS)
    assert s[S_GREF] == pytest.approx(want, rel=1e-12)
    # the curvature of the realised rates within eps of the command's
    assert s[S_AREF] / s[S_GREF] == pytest.approx(2.0 / 6.0, rel=0.08)
    # without the hold the wheel keeps the command and the path is four times wider
    hp0 = hp_vector(fp.replace(curvature_hold=0.0))
    s0 = np.zeros(N_STATE)
    for _ in range(5000):
        _slew_path(s0, 2.0, 6.0, hp0)
    assert s0[S_GREF] == 6.0


def test_yaw_limit_from_the_tilt_torque():
    # a steady yaw costs the tilt motor h alpha_dot: with h = 3 N m s and 5 N m, a share
    # of 0.6 allows 1 rad/s; a smaller yaw_rate_max wins
    assert P.h == pytest.approx(3.0)
    for ymax, share, want in ((1.5, 0.6, 1.0), (0.5, 0.6, 0.5), (1.5, 1.0, 1.5),
                              (2.0, 1.0, 5.0 / 3.0)):
        hp = hp_vector(P.replace(yaw_rate_max=ymax, yaw_tilt_share=share))
        assert yaw_limit_k(hp) == pytest.approx(want, rel=1e-14)


def _reach(task, duration, **keys):
    sc = load_full_scenario(task, "improved", overrides={"duration": duration, **keys})
    assert sc.full.onboard == "model"
    return run_full(sc).summary


# (task, scenario keys, how today's loop ends): starts and settings beyond the paper's
# (rows of the map)
#: line start 0.5 m further from the line (y0 = -0.8 in place of -0.3), default limits;
#: the line law's plan as the map was measured (before the short-line aim cap and
#: v_turn_min = 0.2 of issue 15)
FAR_LINE = {"y0": -0.8, "join_fraction": 0.0, "v_turn_min": 0.3}
CASES = [
    ("line", FAR_LINE, "running"),
    # the paper's position start at a yaw limit of 0.4 rad/s and a slew of 3 rad/s^2
    ("position", {"yaw_rate_max": 0.4, "yaw_accel_max": 3.0}, "running"),
    # the paper's line start at a yaw limit of 1.5 rad/s: the steady tilt torque
    # h alpha_dot = 4.5 N m of the motor's 5 leaves the LQR nothing for its transients
    ("line", {"yaw_rate_max": 1.5, "yaw_accel_max": 10.0}, "tilt range"),
]


def test_the_far_line_start_is_reached_since_the_well_posed_design():
    # the first row of the map: today's loop missed it with the tracking design of
    # before (a yaw friction of 0.01 in its model, a tilt-centring term); on the
    # frictionless design without the conserved momentum (issue 23) it reaches it
    s = _reach("line", 20.0, **FAR_LINE, **OLD)
    assert s["end_reason"] == "running" and s["time_to_goal"] < 15.0


@pytest.mark.parametrize("task, keys, end", CASES[1:])
def test_todays_loop_misses(task, keys, end):
    s = _reach(task, 20.0, **keys, **OLD)
    assert s["end_reason"] == end and s["time_to_goal"] is None


@pytest.mark.parametrize("task, keys, end", CASES)
def test_shaped_loop_reaches(task, keys, end):
    s = _reach(task, 20.0, **keys)
    assert s["end_reason"] == "running"
    assert s["time_to_goal"] is not None and s["time_to_goal"] < 20.0
    assert s["max_abs_tilt"] < P.tilt_max and s["min_normal_force"] > 0


def test_slow_yaw_slew_still_misses():
    # the limit the shaping does not lift: a yaw slew of 1 rad/s^2 at 1 rad/s lags the
    # law's lean-loop steering in heading (a lag, not a cut in curvature); the map gives
    # 2 of 15 starts for both goals at this setting, and the paper's start misses both
    for task in ("position", "line"):
        s = _reach(task, 20.0, yaw_rate_max=1.0, yaw_accel_max=1.0)
        assert s["end_reason"] == "running" and s["time_to_goal"] is None
