"""The improved balance law (task "balance", name "improved"): robustness against Prop. 1.

Robustness here means: parameter mismatch of +-10 % on m, R, I_x between the plant and the
controller's model, sampled control at 1 ms and 5 ms, initial conditions spread around the
Sec. 7.1-style starts (lean error up to 0.15 rad, alpha_dot 0.3..1 rad/s of either sign,
gamma_dot the steady-turn value or not, small or rolling backwards), and the hardware of
``realism = paper`` (sensors and estimator, torque limits and motor lag, compensated joint
friction) in the Monte Carlo study of :mod:`gyrover.studies.robustness`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from gyrover import Params
from gyrover.control import get_controller
from gyrover.control.balance import lean_jerk_coefficients, steady_turn_gamma_dot
from gyrover.control.balance_improved import (
    IMPROVED,
    ImprovedBalanceGains,
    improved_accelerations,
)
from gyrover.model import computed_torque, forward_dynamics
from gyrover.sim import simulate, simulate_batch

H = math.pi / 2
P = Params()
PAPER = get_controller("balance", "paper")


def random_starts(n: int, rng: np.random.Generator) -> np.ndarray:
    """Sec. 7.1-style starts: a third steady turns, a third perturbed, a third barely rolling."""
    e0 = rng.uniform(-0.15, 0.15, n)
    ad0 = rng.uniform(0.3, 1.0, n) * rng.choice([-1.0, 1.0], n)
    bd0 = rng.uniform(-0.1, 0.1, n)
    gd0 = np.array([steady_turn_gamma_dot(P, H + a, b) for a, b in zip(e0, ad0, strict=True)])
    k = np.arange(n) % 3
    gd0 = np.where(k == 1, gd0 * rng.uniform(0.7, 1.3, n) + rng.uniform(-1, 1, n), gd0)
    gd0 = np.where(k == 2, rng.uniform(-0.3, 0.3, n), gd0)
    s0 = np.zeros((n, 8))
    s0[:, 3], s0[:, 5], s0[:, 6], s0[:, 7] = H + e0, ad0, bd0, gd0
    return s0


def mismatched(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(plant, controller) parameter rows: the controller's m, R, I_x off by up to +-10 %."""
    pp = np.tile(P.as_array(), (n, 1))
    pc = pp.copy()
    pc[:, :3] *= rng.uniform(0.9, 1.1, (n, 3))
    pc[:, 3] = 2.0 * pc[:, 2]  # the controller's model keeps the thin disk I_z = 2 I_x
    return pp, pc


def floor_of(gd0, g: ImprovedBalanceGains | None = None):
    g = g or ImprovedBalanceGains()
    return np.maximum(g.gd_min, np.minimum(g.gd_floor, g.floor_frac * np.abs(gd0)))


# ---------------------------------------------------------------- registry and gains
def test_registered_as_torque_level_balance_law():
    c = get_controller("balance", "improved")
    assert c is IMPROVED
    assert (c.task, c.plant, c.n_memory) == ("balance", "torque", 5)
    assert c.extra.get("stateful")  # the lean-offset estimate changes during the run
    assert list(c.gain_vector()) == [float(v) for v in ImprovedBalanceGains().model_dump()
                                     .values()]


@pytest.mark.parametrize("field", list(ImprovedBalanceGains.model_fields))
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "x"])
def test_gains_reject_bad_values(field, bad):
    with pytest.raises(ValidationError):
        ImprovedBalanceGains(**{field: bad})


def test_gains_frozen_and_closed():
    g = ImprovedBalanceGains(kp=30.0)
    assert g.kp == 30.0
    with pytest.raises(ValidationError):
        ImprovedBalanceGains(k1=1.0)  # a Prop. 1 gain is not one of these
    with pytest.raises(ValidationError):
        g.kp = 1.0


# ---------------------------------------------------------------- pointwise properties
def edge_states() -> np.ndarray:
    rows = []
    for beta in (H, H + 0.1, 0.3, math.pi - 0.3, 0.05, math.pi - 0.05):
        for ad, gd in ((0.0, 0.0), (0.0, 2.0), (1.0, 0.0), (-1.0, -1.0), (50.0, -50.0),
                       (1e-300, -1e-300)):
            for bd in (0.0, 3.0):
                rows.append([0.0, 0.0, 0.0, beta, 0.0, ad, bd, gd])
    return np.array(rows)


def test_no_nan_at_edge_states():
    """Finite, bounded commands where Prop. 1 divides by zero (alpha_dot = 0), where the wheel
    stands still, at the fall threshold and beyond it, with the memory from any of them."""
    g = ImprovedBalanceGains()
    S = edge_states()
    for s0 in (S, S[::-1]):  # memory (sign, floor) from each edge state too
        with np.errstate(divide="raise", invalid="raise", over="raise"):
            u5, u6 = improved_accelerations(P, S, s0=s0)
        assert np.all(np.isfinite(u5)) and np.all(np.isfinite(u6))
        assert np.all(np.abs(u5) <= g.u5_max) and np.all(np.abs(u6) <= g.u6_max)
    cs = np.zeros(IMPROVED.n_memory)
    u = np.zeros(2)
    g = IMPROVED.gain_vector()
    for s in S:
        IMPROVED.init(s, P.as_array(), g, np.zeros(1), cs)
        for t in (0.0, 1e-3, 2e-3):
            IMPROVED.law(t, s, P.as_array(), g, np.zeros(1), cs, u)
            assert np.all(np.isfinite(u)) and np.all(np.isfinite(cs))
        assert abs(cs[2]) <= ImprovedBalanceGains().bias_max


def test_a_takeover_mid_run_starts_from_the_live_estimate():
    """A law started at t > 0 (a mode switch, or a restarted controller in the live system)
    gives the command a start at t = 0 gives from the same state, and its observer then
    steps by one period: the memory starts from the live estimate, with no observer step
    over [0, t]. (That step once set u2 to -6 N m at t = 0.5 s and felled the live robot.)"""
    rng = np.random.default_rng(3)
    S = random_starts(12, rng)
    S[:, 6] = rng.uniform(-0.3, 0.3, 12)  # lean rates the observer's model does not predict
    g, pc, ref = IMPROVED.gain_vector(), P.as_array()[:, None], np.zeros(1)

    def two_samples(t0, t1):
        cs, u = np.zeros((IMPROVED.n_memory, 12)), np.zeros((2, 12))
        IMPROVED.init(S.T, pc, g, ref, cs)
        IMPROVED.law(t0, S.T, pc, g, ref, cs, u)
        u_first = u.copy()
        IMPROVED.law(t1, S.T, pc, g, ref, cs, u)
        return u_first, u, np.delete(cs, 3, 0)  # all the memory but the time stamp

    for t0 in (0.48, 7.0):
        dt = (t0 + 0.005) - t0  # the period as the later start sees it
        for a, b in zip(two_samples(t0, t0 + 0.005), two_samples(0.0, dt), strict=True):
            np.testing.assert_array_equal(a, b)


def test_a_takeover_of_a_fast_wheel_keeps_its_direction():
    """A takeover mid-run sees the robot rolling, nearly upright, with a small alpha_dot
    that the estimator's noise makes either sign. The wheel's direction must not depend on
    that noise. (It did: the sign rule took the steady turn's wheel rate at alpha_dot
    itself, unbounded as alpha_dot -> 0; in the live system a switch from position to
    balance at gamma_dot = 4.9 rad/s, alpha_dot = -0.09 rad/s reversed the wheel with
    saturated torques and the robot fell 0.35 s later; its estimate is the first row.)"""
    live = [1.4648, 0.5573, 3.4263, 1.5811529239392343, 55.968, -0.09002106441345693,
            0.0906048056689661, 4.945188628015107]
    rng = np.random.default_rng(11)
    n = 64
    S = np.zeros((n, 8))
    S[:, 3] = H + rng.uniform(-0.02, 0.02, n)
    S[:, 5] = rng.uniform(-0.2, 0.2, n)
    S[:, 6] = rng.uniform(-0.15, 0.15, n)
    S[:, 7] = rng.choice([-1.0, 1.0], n) * rng.uniform(2.0, 6.0, n)
    S[0] = live
    cs = np.zeros((IMPROVED.n_memory, n))
    IMPROVED.init(S.T, P.as_array()[:, None], IMPROVED.gain_vector(), np.zeros(1), cs)
    np.testing.assert_array_equal(cs[0], np.sign(S[:, 7]))  # the memory's wheel sign s_g
    b = simulate_batch(IMPROVED, S, engine="numba", plant_params=P.as_array(), duration=5.0,
                       control_period=5e-3)
    assert not b.fell.any()
    np.testing.assert_array_equal(np.sign(b.final_state[:, 7]), np.sign(S[:, 7]))


def test_torques_realise_the_accelerations():
    """With the exact model the torques give alpha_ddot = u5 and gamma_ddot = u6 (eq. 1)."""
    rng = np.random.default_rng(0)
    S = random_starts(30, rng)
    S[:, 6] = rng.uniform(-0.5, 0.5, 30)
    u5, u6 = improved_accelerations(P, S)
    g, pc = IMPROVED.gain_vector(), P.as_array()[:, None]
    cs, ut = np.zeros((IMPROVED.n_memory, 30)), np.zeros((2, 30))
    IMPROVED.init(S.T, pc, g, np.zeros(1), cs)
    IMPROVED.law(0.0, S.T, pc, g, np.zeros(1), cs, ut)
    u = ut.T
    np.testing.assert_allclose(u, computed_torque(P, S[:, 2:5], S[:, 5:8], np.stack([u5, u6], -1)),
                               rtol=1e-12, atol=1e-12)
    acc = forward_dynamics(P, S[:, 2:5], S[:, 5:8], u)
    np.testing.assert_allclose(acc[:, [0, 2]], np.stack([u5, u6], -1), rtol=1e-9, atol=1e-9)


def test_standing_still_has_no_authority():
    """Why the floor: upright with alpha_dot = gamma_dot = 0 both inputs drop out of the lean
    jerk (h2 = h3 = 0 in eq. 7), while gravity (h1 = G_m) still acts. Balance needs motion."""
    h1, h2, h3 = lean_jerk_coefficients(P, H, 0.0, 0.0)
    assert h2 == 0.0 and h3 == 0.0 and h1 == pytest.approx(P.Gm)
    # with the wheel at its floor the steering authority is J_m * floor
    gd = floor_of(10.0)
    _, h2, _ = lean_jerk_coefficients(P, H, 0.0, gd)
    assert h2 == pytest.approx(-P.Jm * gd)


# ---------------------------------------------------------------- closed loop
def test_nominal_run_converges_and_continuous_control_is_refused():
    """Exact model, 1 ms sampling: upright to 1e-5 rad, alpha_dot -> 0, gamma_dot -> its
    floor with its starting sign. The law keeps memory (the lean-offset estimate), so the
    continuous engine refuses it."""
    s0 = np.array([0, 0, 0, H + 0.1, 0, 0.5, 0, steady_turn_gamma_dot(P, H + 0.1, 0.5)])
    r = simulate(IMPROVED, s0, plant_params=P, duration=15.0, control_period=1e-3)
    assert not r.fell
    # slowest modes: the wheel rate and the offset observer
    assert abs(r["beta"][-1] - H) < 1e-5 and abs(r["beta_dot"][-1]) < 1e-5
    assert abs(r["alpha_dot"][-1]) < 1e-4
    assert r["gamma_dot"][-1] == pytest.approx(floor_of(s0[7]), rel=5e-3)
    with pytest.raises(ValueError, match="memory"):
        simulate(IMPROVED, s0, plant_params=P, duration=1.0, control_period=0)


@pytest.mark.parametrize("gd_sign", [1.0, -1.0])
def test_rolling_backwards_keeps_its_direction(gd_sign):
    """A start rolling backwards (gamma_dot < 0, steering the other way) ends rolling
    backwards at the floor: the law does not reverse the wheel."""
    ad0 = 0.5 * gd_sign
    gd0 = steady_turn_gamma_dot(P, H + 0.1, ad0)
    assert np.sign(gd0) == gd_sign
    s0 = np.array([0, 0, 0, H + 0.1, 0, ad0, 0, gd0])
    r = simulate(IMPROVED, s0, plant_params=P, duration=10.0, control_period=5e-3,
                 engine="numba")
    assert not r.fell
    assert np.all(np.sign(r["gamma_dot"]) == gd_sign)
    assert r["gamma_dot"][-1] == pytest.approx(gd_sign * floor_of(gd0), rel=0.02)


def test_barely_rolling_start_rolls_the_way_the_lean_asks():
    """gamma_dot(0) = +0.2 rad/s but the lean's steady turn needs gamma_dot < 0 (leaning
    -0.12 rad while steering +0.6 rad/s): the wheel's target direction is the lean's."""
    s0 = np.array([0, 0, 0, H - 0.12, 0, 0.6, 0, 0.2])
    assert steady_turn_gamma_dot(P, s0[3], s0[5]) < -5.0
    r = simulate(IMPROVED, s0, plant_params=P, duration=10.0, control_period=5e-3,
                 engine="numba")
    assert not r.fell and abs(r["beta"][-1] - H) < 1e-6
    assert r["gamma_dot"][-1] == pytest.approx(-floor_of(0.2), rel=0.02)


N_ROBUST = 60


@pytest.fixture(scope="module")
def robust_batch():
    rng = np.random.default_rng(20240607)
    s0 = random_starts(N_ROBUST, rng)
    pp, pc = mismatched(N_ROBUST, rng)
    return s0, pp, pc


@pytest.mark.parametrize("period", [1e-3, 5e-3])
def test_mismatch_batch_all_upright_rates_reduced(robust_batch, period):
    """60 seeded random starts, +-10 % model mismatch: none falls, every run ends upright
    (|beta - pi/2| < 0.02 rad, in fact < 1e-4), alpha_dot ends below 1/100 of its start,
    gamma_dot within 10 % of its floor -- which for |gamma_dot(0)| >= 1 rad/s is at most
    0.33 of the start. Prop. 1 on the same runs, for the record."""
    s0, pp, pc = robust_batch
    kw = dict(plant_params=pp, ctrl_params=pc, duration=10.0, control_period=period)
    b = simulate_batch(IMPROVED, s0, engine="numba", **kw)
    fs = b.final_state
    e = np.abs(fs[:, 3] - H)
    assert not b.fell.any()
    assert np.all(e < 0.02) and np.all(e < 1e-4)
    assert np.all(np.abs(fs[:, 5]) < 1e-2 * np.abs(s0[:, 5]))
    fl = floor_of(s0[:, 7])
    np.testing.assert_array_less(np.abs(np.abs(fs[:, 7]) - fl), 0.1 * fl)
    big = np.abs(s0[:, 7]) >= 1.0
    assert big.sum() >= N_ROBUST // 2
    assert np.all(np.abs(fs[big, 7]) < 0.33 * np.abs(s0[big, 7]))
    assert np.all(np.sign(fs[big, 7]) == np.sign(s0[big, 7]))  # a rolling wheel keeps its way
    # Prop. 1 under the same mismatch and starts (reported, not required)
    a = simulate_batch(PAPER, s0, engine="numba", **kw)
    ea = np.abs(a.final_state[:, 3] - H)
    ok_paper = ~a.fell & (ea < 0.02)
    print(f"\nperiod {period:g} s: improved {100.0:.0f} % upright; "
          f"Prop. 1 {100 * ok_paper.mean():.0f} % upright, {100 * a.fell.mean():.0f} % fell")


def test_numba_engine_equals_numpy_engine(robust_batch):
    s0, pp, pc = robust_batch
    k = slice(0, 9)
    kw = dict(plant_params=pp[k], ctrl_params=pc[k], duration=3.0, control_period=5e-3,
              record_period=0.05)
    a = simulate_batch(IMPROVED, s0[k], engine="numpy", **kw)
    b = simulate_batch(IMPROVED, s0[k], engine="numba", **kw)
    for f in ("final_state", "max_abs_lean_error", "final_input"):  # same kernels, same bits
        np.testing.assert_array_equal(getattr(b, f), getattr(a, f), err_msg=f)
    np.testing.assert_array_equal(b.trajectory, a.trajectory)


def test_engines_agree_under_paper_realism(robust_batch):
    """Sensors, estimator, motor lag, torque limits, friction and its compensation: the
    compiled engine still runs the law exactly as the numpy engine does."""
    from gyrover._rng import seed_for
    from gyrover.hardware import Realism, build_robot

    robot = build_robot("torque", Realism.preset("paper"))
    s0, pp, pc = robust_batch
    k = slice(0, 4)
    kw = dict(plant_params=pp[k], ctrl_params=pc[k], robot=robot, hw_params=robot.hp,
              seeds=seed_for(5, np.arange(4)), duration=1.0, control_period=5e-3)
    a = simulate_batch(IMPROVED, s0[k], engine="numpy", **kw)
    b = simulate_batch(IMPROVED, s0[k], engine="numba", **kw)
    for f in ("final_state", "max_abs_lean_error", "final_input"):  # same bits, noise too
        np.testing.assert_array_equal(getattr(b, f), getattr(a, f), err_msg=f)


# ---------------------------------------------------------------- with the hardware layer
def test_lean_offset_estimate_removes_the_steady_turn_of_a_tilt_bias():
    """A tilt sensor reading 0.005 rad too high (everything else exact): without the offset
    observer (w_bias ~ 0) the robot settles leaning -(1 + G_m (k_steer + kd)/(k_steer kp)) b
    in a steady turn J_m alpha_dot floor = G_m e; with it, upright and alpha_dot -> 0."""
    from gyrover.hardware import Realism, build_robot

    rz = Realism.from_values("ideal", {"estimator": True, "tilt": True, "tilt_noise": 0.0,
                                       "tilt_resolution": 0.0})
    robot = build_robot("torque", rz)
    b = rz.tilt_bias
    s0 = np.array([0, 0, 0, H + 0.1, 0, 0.5, 0, steady_turn_gamma_dot(P, H + 0.1, 0.5)])
    g0 = ImprovedBalanceGains()
    gains = np.stack([IMPROVED.gain_vector(g0),
                      IMPROVED.gain_vector(ImprovedBalanceGains(w_bias=1e-9))])
    res = simulate_batch(IMPROVED, np.stack([s0, s0]), engine="numba", plant_params=P.as_array(),
                         gains=gains, robot=robot, hw_params=robot.hp, duration=15.0,
                         control_period=1e-3)
    fs = res.final_state
    assert not res.fell.any()
    lean_off = -(1 + P.Gm * (g0.k_steer + g0.kd) / (g0.k_steer * g0.kp)) * b
    ad_off = P.Gm * lean_off / (P.Jm * floor_of(s0[7]))
    assert fs[1, 3] - H == pytest.approx(lean_off, rel=0.05)
    assert fs[1, 5] == pytest.approx(ad_off, rel=0.05)
    assert abs(fs[0, 3] - H) < 2e-4 and abs(fs[0, 5]) < 0.01 * abs(ad_off)


def test_paper_realism_robustness_study():
    """The issue's criterion, on 40 runs of the Monte Carlo study (realism = paper: sensor
    noise and biases, the estimator, torque limits and motor lag, compensated friction;
    m, R, I_x of the plant within +-10 %; starts spread around the balance default):
    no fall, upright within 0.02 rad at 10 s, both rates below half their start, in at
    least 95 % of the runs (the full 100-run study: `gyrover robustness balance`)."""
    from gyrover.studies.robustness import robustness

    r = robustness("balance", "improved", runs=40, seed=0, overrides={"duration": 10.0})
    print(f"\npaper realism, 40 runs: success {100 * r['success_rate']:.0f} %, fell {r['fell']}, "
          f"alpha_dot ratio p90 {r['final_alpha_dot_ratio']['p90']:.3f}, "
          f"gamma_dot ratio p90 {r['final_gamma_dot_ratio']['p90']:.3f}")
    assert r["realism"] == "paper" and r["fell"] == 0
    assert r["success_rate"] >= 0.95
    assert r["final_lean_error"]["max"] < 0.005


def test_uncompensated_friction_does_not_tip_the_lean_loop():
    """Realism paper without friction compensation: the drive friction holds the wheel
    below its floor. The steering target divides by the actual wheel rate (not by the
    floor, which would scale the lean loop's gain by gd / floor and, below about
    G_m / (kp + G_m) = 0.54, leave gravity uncompensated: a drift into a steady turn with
    alpha_dot ~ 2 rad/s was the result). The criterion still holds in >= 90 % of runs."""
    from gyrover.studies.robustness import robustness

    r = robustness("balance", "improved", runs=20, seed=1,
                   overrides={"duration": 10.0, "friction_comp": 0.0})
    assert r["fell"] == 0 and r["success_rate"] >= 0.9
    assert r["final_lean_error"]["max"] < 0.01
