"""``realism`` on the full robot (gyrover.full.robot: observe_full_hw, deriv_full_hw, the
sensed on-board loops): its sensors' readings against closed forms, the estimates against
the truth, seeds, eq. (29) friction mapped to the full robot's joints, the same bits in
both engines, and the closed loops of the issue's done-when list with realism = paper."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrover._rng import seed_for
from gyrover.control import get_controller
from gyrover.full.control import lqr_gain
from gyrover.full.params import FullParams
from gyrover.full.realism_study import realism_variants
from gyrover.full.robot import (
    E_FLY_RATE,
    EST_STATES,
    N_EM,
    N_STATE,
    S_EST0,
    FullSensors,
    build_full_robot,
    deriv_full,
    deriv_full_hw,
    drive_friction_k,
    hp_vector,
    initial_state,
    observe_full_hw,
    yaw_friction_coefficient_k,
)
from gyrover.full.run import simulate_full
from gyrover.hardware import Realism
from gyrover.hardware import kernels as HK
from gyrover.hardware import layout as HL
from gyrover.scenario import ScenarioError, load_scenario

P = FullParams()
K = lqr_gain(P)
PAPER = Realism.preset("paper")
TWO_PI = 2.0 * math.pi
_FULL = {"theta": 8, "beta_a": 9, "gamma_a": 10, "theta_dot": 11, "beta_a_dot": 12,
         "gamma_a_dot": 13}


def _est(s, name):
    return s[S_EST0 + EST_STATES.index(name)]


def _observe(realism, S, ks, ts, seed=0, sensors=None):
    """Run observe_full_hw over states S[k] (N_STATE, N) at samples ks, times ts."""
    hp = hp_vector(P, K=K, realism=realism, sensors=sensors)
    n = S[0].shape[1]
    H = np.repeat(hp[:, None], n, axis=1)
    em = np.zeros((N_EM, n))
    sh = np.zeros((8, n))
    sd = seed_for(seed, np.arange(n))
    out = []
    with np.errstate(over="ignore"):
        for s, k, t in zip(S, ks, ts, strict=True):
            s = s.copy()
            observe_full_hw(t, k, s, H, sd, em, sh)
            out.append((s, em.copy(), sh.copy()))
    return out


def _states(n=5, rng=None):
    rng = rng or np.random.default_rng(3)
    s8 = np.zeros((n, 8))
    s8[:, 3] = np.pi / 2 + rng.uniform(-0.1, 0.1, n)
    s8[:, 4] = rng.uniform(-3, 3, n)
    s8[:, 5:8] = rng.uniform(-1, 1, (n, 3))
    s = initial_state(P, s8)
    s[:, _FULL["theta"]] = rng.uniform(-0.4, 0.4, n)
    s[:, _FULL["beta_a"]] = rng.uniform(-1.0, 1.0, n)
    s[:, _FULL["gamma_a"]] = rng.uniform(0, 1e4, n)
    return s.T.copy()  # component-first


def test_the_full_robots_encoders_read_their_last_count():
    # swing, gimbal: floor(q cpr / 2 pi) 2 pi / cpr at the first sample (the trackers
    # start at the reading); flywheel rate: the count change over the period / period
    fs = FullSensors(enc_swing_cpr=500, enc_gimbal_cpr=700)
    S0 = _states()
    dt = 1e-3
    S1 = S0.copy()
    S1[_FULL["gamma_a"]] += dt * S0[_FULL["gamma_a_dot"]]
    (s0, em0, _), (s1, em1, _) = _observe(PAPER, [S0, S1], [0, 1], [0.0, dt], sensors=fs)
    for name, cpr in (("theta", 500), ("beta_a", 700)):
        q = TWO_PI / cpr
        want = np.floor(S0[_FULL[name]] / q) * q
        np.testing.assert_array_equal(_est(s0, name), want)
        assert np.all(np.abs(_est(s0, name) - S0[_FULL[name]]) <= q)
    qf = TWO_PI / PAPER.enc_fly_cpr
    counts = np.floor(S1[_FULL["gamma_a"]] / qf) - np.floor(S0[_FULL["gamma_a"]] / qf)
    np.testing.assert_allclose(_est(s1, "gamma_a_dot"), counts * qf / dt, rtol=1e-9)
    np.testing.assert_array_equal(em1[E_FLY_RATE], _est(s1, "gamma_a_dot"))
    # the truth sits within one count of what the counts say
    assert np.all(np.abs(_est(s1, "gamma_a_dot") - S0[_FULL["gamma_a_dot"]]) <= qf / dt)
    # the disk's lean-frame sensors through the disk's kernels (tilt sensor: quantised
    # lean + bias + noise of its own channel)
    sd = seed_for(0, np.arange(S0.shape[1]))
    with np.errstate(over="ignore"):
        tilt = HK.tilt_reading_k(S0[3], PAPER.tilt_bias, PAPER.tilt_noise,
                                 PAPER.tilt_resolution, sd, 0, HL.CH_TILT)
    np.testing.assert_array_equal(em0[HL.E_TILT], tilt)
    r = tilt / PAPER.tilt_resolution
    np.testing.assert_allclose(r, np.round(r), atol=1e-6)


@pytest.mark.parametrize("gap", [0.05, 0.3])
def test_after_a_gap_the_joint_trackers_restart_from_the_readings(gap):
    # samples missed for `gap` s (w dt = 15 and 90 at est_joint_bandwidth 300) while the
    # swing and the gimbal accelerated: the trackers take the readings and their mean
    # rates over the gap; stepped over it, a tracker is far outside its stable step
    fs = FullSensors(enc_swing_cpr=4096, enc_gimbal_cpr=4096)
    S0 = _states()
    S1 = S0.copy()
    for name, acc in (("theta", 2.0), ("beta_a", -3.0)):
        v0 = S0[_FULL[name + "_dot"]]
        S1[_FULL[name]] = S0[_FULL[name]] + v0 * gap + 0.5 * acc * gap * gap
        S1[_FULL[name + "_dot"]] = v0 + acc * gap
    (s0, _, _), (s1, _, _) = _observe(PAPER, [S0, S1], [0, 1], [0.0, gap], sensors=fs)
    for name in ("theta", "beta_a"):
        q = TWO_PI / 4096
        z0 = np.floor(S0[_FULL[name]] / q) * q
        z1 = np.floor(S1[_FULL[name]] / q) * q
        np.testing.assert_array_equal(_est(s1, name), z1)
        np.testing.assert_allclose(_est(s1, name + "_dot"), (z1 - z0) / gap, rtol=1e-12)
        mean_rate = (S1[_FULL[name]] - S0[_FULL[name]]) / gap
        assert np.all(np.abs(_est(s1, name + "_dot") - mean_rate) <= 2 * q / gap)
    # one ordinary sample later the trackers run on from there (no second restart)
    dt = 1e-3
    S2 = S1.copy()
    S2[_FULL["theta"]] += dt * S1[_FULL["theta_dot"]]
    *_, (s2, _, _) = _observe(PAPER, [S0, S1, S2], [0, 1, 2], [0.0, gap, gap + dt],
                              sensors=fs)
    assert np.all(np.abs(_est(s2, "theta") - S2[_FULL["theta"]]) < 0.01)


def test_noise_statistics_and_seeds():
    # the roll gyro over 4000 seeded runs: std = gyro_noise, mean = bias, quantised
    n = 4000
    S = np.repeat(_states(1), n, axis=1)
    (_, em_a, _), = _observe(PAPER, [S], [0], [0.0], seed=5)
    (_, em_b, _), = _observe(PAPER, [S], [0], [0.0], seed=5)
    (_, em_c, _), = _observe(PAPER, [S], [0], [0.0], seed=6)
    g = em_a[HL.E_GX] - S[6]
    assert np.std(g) == pytest.approx(PAPER.gyro_noise, rel=0.05)
    assert np.mean(g) == pytest.approx(PAPER.gyro_bias_roll, abs=4 * PAPER.gyro_noise / n**0.5)
    np.testing.assert_array_equal(em_a, em_b)  # the same seed repeats it
    assert np.mean(em_a[HL.E_GX] != em_c[HL.E_GX]) > 0.5  # another seed changes it


def test_switched_off_sensors_and_estimator_give_the_truth():
    S0 = _states()
    (s, _, sh), = _observe(Realism(), [S0], [0], [0.0])
    for name in EST_STATES:
        idx = {"beta": 3, "gamma": 4, "alpha_dot": 5, "beta_dot": 6, "gamma_dot": 7}
        true = S0[idx[name]] if name in idx else S0[_FULL[name]]
        np.testing.assert_array_equal(_est(s, name), true)
    np.testing.assert_array_equal(sh, S0[:8])


def _stand(realism, s8, duration, engine="numpy", seeds=(0,), sensors=None, record=0.01):
    rb = build_full_robot(P, "lqr", K=K, realism=realism, sensors=sensors)
    n = len(seeds)
    s0 = np.repeat(initial_state(P, np.asarray(s8, dtype=float))[None], n, axis=0)
    return simulate_full(get_controller("stand", "lqr"), rb, s0,
                         ctrl_params=P.disk_params().as_array(), duration=duration,
                         engine=engine, seeds=np.array([seed_for(s, 0) for s in seeds]),
                         record_period=record)


S_LEAN = [0, 0, 0, 1.62, 0, 0, 0, 0]


def test_all_pieces_off_is_the_ideal_robot_bit_for_bit():
    a = _stand(None, S_LEAN, 0.1)
    b = _stand(Realism(), S_LEAN, 0.1)
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    # every state but the estimate registers (the ideal robot has none to fill)
    np.testing.assert_array_equal(a.final_state[:, :S_EST0], b.final_state[:, :S_EST0])


def test_numpy_and_compiled_engines_agree_with_realism_paper():
    seeds = (0, 1, 7)
    a = _stand(PAPER, S_LEAN, 0.15, "numpy", seeds)
    b = _stand(PAPER, S_LEAN, 0.15, "numba", seeds)
    assert a.reason == ["running"] * 3
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    np.testing.assert_array_equal(a.final_state, b.final_state)
    np.testing.assert_array_equal(a.status, b.status)
    # the seed changes the noise (and so the run); the same seed repeats it
    assert not np.array_equal(a.final_state[0], a.final_state[1])
    c = _stand(PAPER, S_LEAN, 0.15, "numpy", (7,))
    np.testing.assert_array_equal(c.final_state[0], a.final_state[2])


def test_model_following_loop_same_bits_in_both_engines_with_realism_paper():
    # Prop. 1 through the sensed model-following loop, with friction and the camera
    v = [{}, {"friction_comp": 0.0}]
    a, b = (realism_variants("balance", "paper", 0.1, v, engine=e) for e in ("numpy", "numba"))
    assert a.reason == ["running", "running"]
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    np.testing.assert_array_equal(a.final_state, b.final_state)


def test_estimates_close_to_the_truth_in_a_quiet_run():
    # record every control sample, replay the robot's observe over the recorded true
    # states (observe depends on t, k, the state, hp and the seed only)
    r = _stand(PAPER, S_LEAN, 1.0, "numba", record=1e-3)
    assert r.reason == ["running"]
    cols = {n: r.column(n) for n in ("t", "x", "y", "alpha", "beta", "gamma", "alpha_dot",
                                     "beta_dot", "gamma_dot", *_FULL)}
    T = len(cols["t"])
    S = []
    for k in range(T):
        s = np.zeros((N_STATE, 1))
        for j, n in enumerate(("x", "y", "alpha", "beta", "gamma", "alpha_dot", "beta_dot",
                               "gamma_dot")):
            s[j] = cols[n][k]
        for n, j in _FULL.items():
            s[j] = cols[n][k]
        S.append(s)
    out = _observe(PAPER, S, list(range(T)), list(cols["t"]), seed=0)
    late = slice(T // 2, T)  # after the filters' start
    err = {n: np.array([_est(o[0], n)[0] for o in out])[late] - cols[n][late]
           for n in ("beta", "theta", "beta_a", "theta_dot", "beta_a_dot", "gamma_a_dot")}
    assert np.abs(err["beta"]).max() < PAPER.tilt_bias + 0.003  # the tilt sensor's bias
    q = TWO_PI / 4096
    assert np.abs(err["theta"]).max() < 2 * q and np.abs(err["beta_a"]).max() < 2 * q
    assert np.sqrt(np.mean(err["theta_dot"] ** 2)) < 0.5
    assert np.sqrt(np.mean(err["beta_a_dot"] ** 2)) < 0.5
    assert np.abs(err["gamma_a_dot"]).max() <= TWO_PI / PAPER.enc_fly_cpr / 1e-3 + 1e-6


def test_friction_maps_to_the_drive_joint_and_the_contact_yaw():
    rng = np.random.default_rng(4)
    S = _states(6, rng)
    S[14] = rng.uniform(-1, 1, 6)  # held drive torque
    # closed form: c_eff(w) w = c_yaw w + F(w) of eq. (29)
    r = Realism.from_values("ideal", {"friction": True})
    hp = hp_vector(P, realism=r)
    w = np.array([-2.0, -0.05, 0.0, 1e-4, 0.3, 4.0])
    F = HK.friction_k(w, r.friction_mu_v_alpha, r.friction_mu_d_alpha, r.friction_mu_s_alpha,
                      r.friction_D, r.friction_eps)
    np.testing.assert_allclose(yaw_friction_coefficient_k(hp, w) * w, P.c_yaw * w + F,
                               rtol=1e-13, atol=1e-15)
    # viscous alpha friction only: the full model's own c_yaw, exactly its derivation's
    # yaw damping on omega_D . N.z
    rv = Realism.from_values("ideal", {"friction": True, "friction_mu_d_alpha": 0.0,
                                       "friction_mu_s_alpha": 0.0, "friction_mu_v_gamma": 0.0,
                                       "friction_mu_d_gamma": 0.0,
                                       "friction_mu_s_gamma": 0.0})
    Pv = P.replace(c_yaw=P.c_yaw + rv.friction_mu_v_alpha)
    H = np.repeat(hp_vector(P, realism=rv)[:, None], 6, axis=1)
    Hv = np.repeat(hp_vector(Pv)[:, None], 6, axis=1)
    d1, d2 = np.zeros_like(S), np.zeros_like(S)
    deriv_full_hw(None, H, S, None, d1)
    deriv_full(None, Hv, S, None, d2)
    np.testing.assert_allclose(d1, d2, rtol=1e-12, atol=1e-12)
    # gamma friction at the drive joint: the drive torque less F(gamma_dot - theta_dot)
    rg = Realism.from_values("ideal", {"friction": True, "friction_mu_v_alpha": 0.0,
                                       "friction_mu_d_alpha": 0.0, "friction_mu_s_alpha": 0.0})
    H = np.repeat(hp_vector(P, realism=rg)[:, None], 6, axis=1)
    Fg = drive_friction_k(H, S[7] - S[11])
    np.testing.assert_allclose(Fg, HK.friction_k(S[7] - S[11], rg.friction_mu_v_gamma,
                                                 rg.friction_mu_d_gamma, rg.friction_mu_s_gamma,
                                                 rg.friction_D, rg.friction_eps), rtol=1e-15)
    S2 = S.copy()
    S2[14] = S[14] - Fg
    deriv_full_hw(None, H, S, None, d1)
    deriv_full(None, np.repeat(hp_vector(P)[:, None], 6, axis=1), S2, None, d2)
    np.testing.assert_allclose(d1[:14], d2[:14], rtol=1e-12, atol=1e-12)


def test_loader_accepts_realism_for_the_full_robot():
    sc = load_scenario("stand", "lqr", overrides={"realism": "paper", "gyro_noise": "0.01",
                                                  "enc_swing_cpr": "1024"}, robot="full")
    assert sc.full.realism.gyro_noise == 0.01 and sc.full.sensors.enc_swing_cpr == 1024
    assert sc.values["realism"] == "paper" and "act_torque_lag" not in sc.values
    assert load_scenario("stand", "lqr", robot="full").full.realism is None
    with pytest.raises(ScenarioError, match="does not apply"):
        load_scenario("stand", "lqr", overrides={"slope": "0.1"}, robot="full")
    with pytest.raises(ValueError, match="push"):
        build_full_robot(P, "none", realism=Realism.from_values("ideal", {"push": True}))


def test_slow_joint_rate_trackers_destabilise_the_standstill_lqr():
    # finding: the LQR's tilt-rate damping (K = 1.03 N m s on Ix_f = 0.003 kg m^2, about
    # 340 1/s) is faster than a 100 rad/s tracker; at 300 rad/s (the default) it stands
    fast = _stand(Realism.from_values("ideal", {"estimator": True}), S_LEAN, 0.15)
    slow = _stand(Realism.from_values("ideal", {"estimator": True}), S_LEAN, 0.15,
                  sensors=FullSensors(est_joint_bandwidth=100.0))
    assert fast.reason == ["running"]
    assert slow.reason == ["tilt rate"] and slow.t_end[0] < 0.1


# ---------------------------------------------------------------- closed loops, realism paper
def test_stand_lqr_realism_paper_walks_the_tilt_to_its_range():
    # gyrover run stand --robot full --controller lqr --set realism=paper --duration 20:
    # the lean holds (within 0.05 rad) but the flywheel tilt walks to its 1.2 rad range
    # at 14 s: the contact's yaw friction of eq. (29) (mu_d 0.1 N m) stops the
    # precession that the tilt sensor's 5 mrad bias asks for; without friction it stands
    # (python -m gyrover.full.realism_study stand lqr 20 friction=0 prints these runs)
    r = realism_variants("stand", "lqr", 20.0, [{}, {"friction": False}])
    assert r.reason == ["tilt range", "running"]
    assert 10.0 < r.t_end[0] < 18.0
    assert r.max_abs_lean_error[0] < 0.06
    assert np.abs(r.column("beta_a", 1)).max() < 0.2


def test_prop1_balances_with_realism_paper():
    # Prop. 1 through model following, from the scenario's start, with the paper's
    # sensors, estimator and friction
    r = realism_variants("balance", "paper", 12.0, [{}])
    assert r.reason == ["running"]
    assert abs(r.final_state[0, 3] - math.pi / 2) < 0.02  # the task's goal


#: (shaped loop: most seeds that reach the goal, largest miss distance [m]) by task
_SHAPED = {"position": (0, 0.065), "line": (4, 0.045)}


@pytest.mark.parametrize("task", ["position", "line"])
def test_improved_laws_pass_their_goals_closely_with_realism_paper(task):
    # finding: with the paper's sensing, the model loop's reference shaping (the defaults
    # curvature_hold = 1, yaw_tilt_share = 0.6) makes the robot pass the position goal
    # at 55-64 mm, outside the 50 mm tolerance, with each of 4 seeds (the line's at
    # 23-41 mm: reached with all 4); the unshaped loop (curvature_hold = 0,
    # yaw_tilt_share = 1) passes at 7-25 mm and reaches both with every seed (python -m
    # gyrover.full.realism_study TASK improved 40 curvature_hold=0,yaw_tilt_share=1
    # --seeds 0,1,2,3). With the tracking design of before (a yaw friction of 0.01 in the
    # design model, so a tilt-centring term that this well-posed frictionless design
    # has not: issue 23) the shaped loop passed the position goal at 44-56 mm and reached
    # it with 3 of 4 seeds
    shaped, unshaped, reached = [], [], 0
    for seed in range(4):
        r = realism_variants(task, "improved", 13.0,
                             [{}, {"curvature_hold": 0, "yaw_tilt_share": 1}], seed=seed)
        assert r.reason == ["running", "running"]
        shaped.append(r.min_distance[0])
        unshaped.append(r.min_distance[1])
        reached += int(np.isfinite(r.time_to_goal[0]))
        assert np.isfinite(r.time_to_goal[1])
    assert max(unshaped) < 0.03
    most, far = _SHAPED[task]
    assert max(shaped) < far and reached == most
