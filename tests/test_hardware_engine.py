"""Hardware robots in the engines: realism=ideal is the ideal robot bit for bit; the same
seed gives the same run bit for bit and different seeds differ; the numpy and numba
engines agree with realism=paper; the estimate the controller saw can be replayed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrover import Params
from gyrover._rng import seed_for
from gyrover.control import get_controller
from gyrover.control.balance import steady_turn_gamma_dot
from gyrover.hardware import Realism, build_robot, replay_estimates
from gyrover.hardware.settings import SWITCHES
from gyrover.scenario import load_scenario
from gyrover.sim import ideal_robot, simulate, simulate_batch

P = Params()
H = math.pi / 2
BAL = get_controller("balance", "paper")
POS = get_controller("position", "paper")
FIELDS = ("fell", "t_fall", "max_abs_lean_error", "min_distance", "time_to_goal",
          "final_input")


def balance_starts() -> np.ndarray:
    rows = []
    for b0, ad0 in ((H + 0.1, 0.5), (H - 0.08, -0.4), (H + 0.05, 0.3)):
        rows.append([0, 0, 0, b0, 0, ad0, 0, steady_turn_gamma_dot(P, b0, ad0)])
    return np.array(rows)


def position_setup():
    sc = load_scenario("position", "paper")
    s0 = np.repeat(sc.s0[None], 3, 0)
    s0[:, 0] += [0.0, -1.0, 0.5]
    s0[:, 2] = [0.0, 2.0, -1.0]
    s0[:, 3] += [0.0, 0.03, -0.02]
    return s0, dict(gains=POS.gain_vector(sc.gains), ref=sc.ref, distance=sc.task.distance)


def _kw(duration, **extra):
    return dict(plant_params=P.as_array(), duration=duration, control_period=1e-3,
                record_period=1e-3, seeds=seed_for(3, np.arange(3)), **extra)


def _same(a, b):
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    np.testing.assert_array_equal(a.final_state[:, :8], b.final_state[:, :8])
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


ALL_OFF = {k: False for k in SWITCHES} | {"friction_comp": 0.0}


@pytest.mark.parametrize("realism", [Realism.preset("ideal"),
                                     Realism.from_values("paper", ALL_OFF)],
                         ids=["ideal", "paper-all-off"])
def test_realism_ideal_is_the_ideal_robot_bit_for_bit_torque(realism):
    rb = build_robot("torque", realism)
    s0 = balance_starts()
    for engine, T in (("numba", 4.0), ("numpy", 0.3)):
        a = simulate_batch(BAL, s0, engine=engine, **_kw(T))
        b = simulate_batch(BAL, s0, engine=engine, robot=rb, hw_params=rb.hp, **_kw(T))
        _same(a, b)


def test_realism_ideal_is_the_ideal_robot_bit_for_bit_velocity():
    s0, kw = position_setup()
    for realism in (Realism.preset("ideal"), Realism.from_values("paper", ALL_OFF)):
        rb = build_robot("velocity", realism)
        a = simulate_batch(POS, s0, engine="numpy", robot=ideal_robot("velocity"), **_kw(0.6, **kw))
        b = simulate_batch(POS, s0, engine="numpy", robot=rb, hw_params=rb.hp, **_kw(0.6, **kw))
        _same(a, b)


def test_same_seed_same_run_bit_for_bit_different_seeds_differ():
    for c, kind, s0, kw in ((BAL, "torque", balance_starts()[:1], {}),
                            (POS, "velocity", position_setup()[0][:1], position_setup()[1])):
        rb = build_robot(kind, Realism.preset("paper"))
        s3 = np.repeat(s0, 3, 0)
        seeds = np.array([11, 11, 12], dtype=np.uint64)
        args = dict(plant_params=P.as_array(), robot=rb, hw_params=rb.hp, duration=1.5,
                    record_period=1e-3, **kw)
        b = simulate_batch(c, s3, engine="numba", seeds=seeds, **args)
        again = simulate_batch(c, s3, engine="numba", seeds=seeds, **args)
        np.testing.assert_array_equal(b.trajectory, again.trajectory)
        tr = b.trajectory
        np.testing.assert_array_equal(tr[:, 0], tr[:, 1])  # same seed in one batch
        assert not np.array_equal(tr[:, 0], tr[:, 2])  # another seed
        assert np.any(tr[1:, 0, 9:11] != tr[1:, 2, 9:11])  # the commands differ early on
        # through simulate(): the same seed gives the same run; seeds differ
        one = dict(plant_params=P, robot=rb, hw_params=rb.hp, duration=0.5, ref=kw.get("ref"))
        r1 = simulate(c, s0[0], seed=5, **one)
        r2 = simulate(c, s0[0], seed=5, **one)
        r3 = simulate(c, s0[0], seed=6, **one)
        np.testing.assert_array_equal(r1.data, r2.data)
        assert not np.array_equal(r1.data, r3.data)


@pytest.mark.parametrize("kind", ["torque", "velocity"])
def test_numpy_and_numba_engines_agree_with_paper_realism(kind):
    rb = build_robot(kind, Realism.preset("paper"))
    if kind == "torque":
        c, s0, kw = BAL, balance_starts(), {}
    else:
        (s0, kw), c = position_setup(), POS
    a = simulate_batch(c, s0, engine="numpy", robot=rb, hw_params=rb.hp, **_kw(1.0, **kw))
    b = simulate_batch(c, s0, engine="numba", robot=rb, hw_params=rb.hp, **_kw(1.0, **kw))
    # the same bits: both engines run the same kernels, built from correctly rounded IEEE
    # operations only (gyrover.elementary; docs/numerics.md)
    up = ~a.fell
    np.testing.assert_array_equal(b.trajectory[:, up], a.trajectory[:, up])
    np.testing.assert_array_equal(b.final_state, a.final_state)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(b, f), getattr(a, f), err_msg=f)
    # the limits hold in the runs: commands (recorded after on_sample) and motor torques
    paper = Realism.preset("paper")
    tmax = np.array([paper.act_steer_torque_max, paper.act_drive_torque_max])
    lim = tmax if kind == "torque" else np.array([paper.act_steer_rate_max,
                                                  paper.act_drive_rate_max])
    assert np.all(np.abs(a.trajectory[:, up, 9:11]) <= lim)
    assert np.all(np.abs(a.final_state[:, 8:10]) <= tmax)
    # they are in fact identical bit for bit on this platform (noise, friction smoothing,
    # sensor timing use only correctly rounded operations)
    np.testing.assert_array_equal(b.trajectory[:, up], a.trajectory[:, up])


def test_estimator_on_a_balance_run_and_exact_replay():
    """Paper realism, Prop. 1 from its default start: the lean estimate stays within the
    tilt sensor's bias (+ a little) of the true lean; replaying the estimator on the
    recorded run gives the very commands the controller issued."""
    rb = build_robot("torque", Realism.preset("paper"))
    s0 = balance_starts()[0]
    res = simulate(BAL, s0, plant_params=P, robot=rb, hw_params=rb.hp, seed=1, duration=1.5,
                   record_period=1e-3)
    est = replay_estimates(rb, res.data, seed=1)
    paper = Realism.preset("paper")
    e_beta = est[:, 3] - res["beta"]
    late = res.t > 0.2
    assert np.max(np.abs(e_beta)) < paper.tilt_bias + 0.005
    assert np.max(np.abs(e_beta[late] - paper.tilt_bias)) < 0.004
    assert np.max(np.abs(est[:, 6] - res["beta_dot"])) < 5 * paper.gyro_noise
    assert np.max(np.abs(est[:, 5] - res["alpha_dot"])) < 5 * paper.gyro_noise
    assert np.max(np.abs(est[late, 7] - res["gamma_dot"][late])) < 0.3
    assert np.max(np.hypot(est[:, 0] - res["x"], est[:, 1] - res["y"])) < 0.03
    # replay is exact: law(estimate) + on_sample reproduces the recorded input
    pc, g, ref = P.as_array(), BAL.gain_vector(), np.zeros(1)
    cs = np.zeros(BAL.n_memory)
    BAL.init(est[0], pc, g, ref, cs)
    u = np.zeros(2)
    for k in range(0, len(res.t) - 1, 7):
        BAL.law(res.t[k], est[k], pc, g, ref, cs, u)
        rb.on_sample(res.t[k], res.data[k, 1:9], u, rb.hp)
        np.testing.assert_allclose(u, res.data[k, 9:11], rtol=0, atol=1e-12)
