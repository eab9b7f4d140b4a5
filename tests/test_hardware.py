"""Hardware layer, piece by piece: settings, friction eq. (29), noise, sensors, camera,
estimator memory, actuators, push, slope. Numpy engine / direct kernel calls only."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import BaseModel, ConfigDict

from gyrover import Params
from gyrover.control.base import Controller
from gyrover.hardware import Realism, build_robot, hp_vector, read_sensors, realism_keys
from gyrover.hardware import kernels as K
from gyrover.hardware.layout import (
    CAM_BUF,
    H_TMAX_A,
    H_TMAX_G,
    HP_NAMES,
    N_EM,
    N_HP,
)
from gyrover.hardware.settings import SWITCHES
from gyrover.model import torque_deriv_k
from gyrover.sim import simulate

P = Params()
H = math.pi / 2


# ------------------------------------------------------------------------ settings
def test_presets_and_keys():
    ideal, paper = Realism.preset("ideal"), Realism.preset("paper")
    assert ideal == Realism() and ideal.label() == "ideal" and paper.label() == "paper"
    keys = realism_keys()
    assert keys == ideal.model_dump() and set(keys) == set(Realism.model_fields)
    assert all(not keys[k] for k in SWITCHES)
    for k in ("estimator", "enc", "gyro", "tilt", "accel", "camera", "actuators", "friction"):
        assert getattr(paper, k) is True
    assert paper.friction_comp == 1.0 and not paper.push and paper.slope == 0.0
    assert not paper.friction_lean
    # the two presets share every number; they differ by the switches and friction_comp
    assert set(paper.changed("ideal")) <= set(SWITCHES) | {"friction_comp"}
    # paper's coefficients of eq. (29)
    assert (paper.friction_mu_v_alpha, paper.friction_mu_v_beta, paper.friction_mu_v_gamma) == (
        0.17, 0.15, 0.09)
    assert (paper.friction_mu_d_alpha, paper.friction_mu_d_beta, paper.friction_mu_d_gamma) == (
        0.1, 0.1, 0.07)
    assert (paper.friction_mu_s_alpha, paper.friction_mu_s_beta, paper.friction_mu_s_gamma) == (
        0.3, 0.25, 0.1)
    assert (paper.camera_px_x, paper.camera_px_y) == (768, 576)


def test_every_key_is_documented():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "hardware.md").read_text()
    missing = [k for k in Realism.model_fields if f"`{k}`" not in doc]
    assert not missing, f"keys missing from docs/hardware.md: {missing}"


def test_from_values_overrides_and_errors():
    r = Realism.from_values("ideal", {"friction": "1", "gyro_noise": "0.01", "enc_wheel_cpr": 2048})
    assert r.friction is True and r.gyro_noise == 0.01 and r.enc_wheel_cpr == 2048
    assert r.label() == "custom" and r.changed() == {"friction": True, "gyro_noise": 0.01,
                                                     "enc_wheel_cpr": 2048}
    assert Realism.from_values("paper", {}) == Realism.preset("paper")
    bad = [("nonsense", {}), ("ideal", {"gyro_nois": 1.0}), ("ideal", {"gyro_noise": -1.0}),
           ("ideal", {"camera_px_x": 0}), ("ideal", {"est_camera_gain": 1.5}),
           ("ideal", {"friction": "maybe"}), ("ideal", {"slope": 1.0}),
           ("ideal", {"tilt_bias": math.nan}), ("ideal", {"camera_latency": 1.0})]
    for name, ov in bad:
        with pytest.raises(ValueError) as e:
            Realism.from_values(name, ov)
        assert "\n" not in str(e.value), str(e.value)
    with pytest.raises(ValueError):
        Realism(gyro_nois=1.0)
    with pytest.raises(ValueError):  # frozen
        Realism().gyro_noise = 1.0  # type: ignore[misc]


def test_hp_layout():
    hp = hp_vector(Realism.preset("paper"))
    assert hp.shape == (N_HP,) == (len(HP_NAMES),) and np.all(np.isfinite(hp))
    hi = hp_vector(Realism.preset("ideal"))
    assert hi[H_TMAX_A] == math.inf and hi[H_TMAX_G] == math.inf  # unlimited when off
    for kind, ns in (("torque", 10), ("velocity", 8)):
        r = build_robot(kind, Realism())
        assert r.n_state == ns and r.n_em == N_EM and r.kind == kind and r.name == "ideal"
    assert build_robot("velocity", Realism.preset("paper")).n_state == 12
    with pytest.raises(ValueError):
        build_robot("wheelbarrow", Realism())


# ------------------------------------------------------------------------ friction
def test_friction_eq29_hand_values():
    """Eq. (29) with the paper's coefficients, D = 0.1, eps = 0.01, at hand-computed points."""
    D, eps = 0.1, 0.01
    # alpha at qd = 0.5: 0.17*0.5 + (0.1 + 0.2 e^-5) * 0.5/sqrt(0.25 + 1e-4)
    want = 0.085 + (0.1 + 0.2 * math.exp(-5.0)) * (0.5 / math.sqrt(0.2501))
    assert K.friction_k(0.5, 0.17, 0.1, 0.3, D, eps) == pytest.approx(want, rel=1e-15)
    assert want == pytest.approx(0.1863, abs=1e-4)
    # gamma at qd = -7.76 (the steady turn of the balance start): -(0.09*7.76 + 0.07) to 1e-6
    assert K.friction_k(-7.76, 0.09, 0.07, 0.1, D, eps) == pytest.approx(-0.7684, abs=1e-5)
    # near zero: static level reached at a few eps, continuous and odd through 0
    assert K.friction_k(0.0, 0.17, 0.1, 0.3, D, eps) == 0.0
    assert K.friction_k(0.05, 0.17, 0.1, 0.3, D, eps) == pytest.approx(
        0.17 * 0.05 + (0.1 + 0.2 * math.exp(-0.5)) * 0.05 / math.sqrt(0.0025 + 1e-4), rel=1e-15)
    x = np.linspace(-1, 1, 2001)
    f = K.friction_k(x, 0.17, 0.1, 0.3, D, eps)
    np.testing.assert_array_equal(K.friction_k(-x, 0.17, 0.1, 0.3, D, eps), -f)
    # the smoothing only matters within a few eps of zero: |sgn_eps - sgn| < 0.5 (eps/qd)^2
    big = np.abs(x) > 10 * eps
    exact = 0.17 * x + (0.1 + 0.2 * np.exp(-np.abs(x) / D)) * np.sign(x)
    assert np.max(np.abs(f - exact)[big]) < 0.3 * 0.5 * 0.01
    # steepest slope at 0: mu_v + mu_s / eps (sets the RK4 step limit, docs/hardware.md)
    h = 1e-7
    slope0 = (K.friction_k(h, 0.17, 0.1, 0.3, D, eps) - K.friction_k(-h, 0.17, 0.1, 0.3, D, eps))
    assert slope0 / (2 * h) == pytest.approx(0.17 + 0.3 / eps, rel=1e-6)


def test_friction_acts_on_alpha_gamma_only_and_compensation():
    s = np.array([0, 0, 0, H, 0, 0.5, 0.2, -3.0, 0, 0])
    ds0, ds1 = np.zeros(10), np.zeros(10)
    pp = P.as_array()
    K.deriv_torque(pp, hp_vector(Realism()), s, np.zeros(2), ds0)
    rf = Realism.from_values("ideal", {"friction": True})
    K.deriv_torque(pp, hp_vector(rf), s, np.zeros(2), ds1)
    fa = K.friction_k(0.5, 0.17, 0.1, 0.3, 0.1, 0.01)
    fg = K.friction_k(-3.0, 0.09, 0.07, 0.1, 0.1, 0.01)
    # at the upright M is diagonal: alpha_ddot = -F_a / Ix, gamma_ddot = -F_g / M33
    assert ds1[5] - ds0[5] == pytest.approx(-fa / P.Ix, rel=1e-12)
    assert ds1[7] - ds0[7] == pytest.approx(-fg / (P.Iz + P.m * P.R**2), rel=1e-12)
    assert ds1[6] == ds0[6]  # beta is not a joint: no friction unless friction_lean
    rl = Realism.from_values("ideal", {"friction": True, "friction_lean": True})
    K.deriv_torque(pp, hp_vector(rl), s, np.zeros(2), ds1)
    fb = K.friction_k(0.2, 0.15, 0.1, 0.25, 0.1, 0.01)
    assert ds1[6] - ds0[6] == pytest.approx(-fb / P.M22, rel=1e-12)
    # compensation: on_sample adds the model's friction at this sample's joint rates
    u = np.array([0.1, 0.2])
    K.on_sample_torque(0.0, s, u, hp_vector(rf.model_copy(update={"friction_comp": 1.0})))
    assert u[0] == 0.1 + fa and u[1] == 0.2 + fg
    # it compensates the robot's friction: nothing to compensate with friction off
    u = np.array([0.1, 0.2])
    K.on_sample_torque(0.0, s, u, hp_vector(Realism(friction_comp=1.0)))
    assert u[0] == 0.1 and u[1] == 0.2


# --------------------------------------------------------------------------- noise
def test_noise_moments_channels_and_seed():
    from gyrover._rng import seed_for

    sd = seed_for(5, np.arange(100_000))
    with np.errstate(over="ignore"):
        a = K.noise_k(sd, 3, 1)
        b = K.noise_k(sd, 3, 2)
        c = K.noise_k(sd, 4, 1)
        again = K.noise_k(sd, 3, 1)
    np.testing.assert_array_equal(a, again)
    # 10^5 draws: the standard errors of the mean, std and 4th moment are 0.0032, 0.0022
    # and 0.031; the bounds are about 3 to 4 of them
    assert abs(a.mean()) < 0.012 and abs(a.std() - 1.0) < 0.008
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.012 and abs(np.corrcoef(a, c)[0, 1]) < 0.012
    assert np.mean(a**4) == pytest.approx(3.0, abs=0.12)  # Gaussian (Box-Muller)
    assert 3.5 < np.max(np.abs(a)) < 6.0  # unbounded tails: max of 10^5 |N(0,1)| ~ 4.4


# ------------------------------------------------------------------------- sensors
def test_sensors_off_read_exact_values():
    s = np.array([0.3, -0.2, 0.4, H + 0.05, 1.234, 0.5, -0.1, 6.0])
    rd = read_sensors(Realism(), s)
    assert rd["gyro_yaw"] == 0.5 * math.sin(H + 0.05) and rd["gyro_roll"] == -0.1
    assert rd["gyro_pitch"] == 0.5 * math.cos(H + 0.05)
    assert rd["tilt_lean"] == H + 0.05 and rd["enc_wheel"] == 1.234
    assert rd["camera_in_view"]


def test_sensor_resolution_bias_and_encoder_quantization():
    r = Realism.from_values("paper", {"gyro_noise": 0.0, "tilt_noise": 0.0})
    beta = H + np.linspace(-0.2, 0.2, 4001)
    s = np.zeros((beta.size, 8))
    s[:, 3] = beta
    s[:, 6] = np.linspace(-1, 1, beta.size)
    s[:, 4] = np.linspace(0, 0.1, beta.size)
    rd = read_sensors(r, s)
    # readings are on the resolution grid, within half a step of true + bias
    q = r.gyro_resolution
    np.testing.assert_allclose(rd["gyro_roll"] / q, np.round(rd["gyro_roll"] / q), atol=1e-6)
    assert np.max(np.abs(rd["gyro_roll"] - (s[:, 6] + r.gyro_bias_roll))) <= q / 2 + 1e-15
    qt = r.tilt_resolution
    assert np.max(np.abs(rd["tilt_lean"] - (beta + r.tilt_bias))) <= qt / 2 + 1e-15
    # encoder: angle of the last count passed, steps of 2 pi / cpr
    qe = 2 * math.pi / r.enc_wheel_cpr
    steps = np.unique(np.round(np.diff(np.unique(rd["enc_wheel"])) / qe, 9))
    np.testing.assert_array_equal(steps, [1.0])
    assert np.all((s[:, 4] - rd["enc_wheel"] >= -1e-15) & (s[:, 4] - rd["enc_wheel"] < qe))
    # unused sensors are modelled: flywheel rate quantized by counts per control period
    qf = 2 * math.pi / r.enc_fly_cpr / 1e-3
    assert abs(rd["enc_fly_rate"][0] - r.enc_fly_spin) < qf
    assert np.all(np.isfinite(rd["accel_lateral"])) and np.all(np.abs(rd["tilt_pitch"]) < 0.01)


def test_accelerometer_lateral_specific_force():
    """Upright and rolling straight: zero lateral specific force; leaning at rest:
    f_y = R beta_ddot + g cos(beta) (the lean acceleration of eq. 6)."""
    pp = P.as_array()
    s = np.array([0, 0, 0, H, 0, 0, 0, 5.0])
    assert abs(K.accelerometer_true_k(pp, s, 0.0, 0.0)) < 1e-12
    b = H + 0.1
    s = np.array([0, 0, 0, b, 0, 0, 0, 0.0])
    bdd = -P.Gm * math.cos(b)
    assert K.accelerometer_true_k(pp, s, 0.0, 0.0) == pytest.approx(
        P.R * bdd + P.g * math.cos(b), rel=1e-12)


def test_camera_quantization_step_is_fov_over_pixels():
    r = Realism.from_values("paper", {"camera_noise": 0.0})
    x = np.linspace(0.0, 1.0, 20001)
    s = np.zeros((x.size, 8))
    s[:, 0] = x
    s[:, 1] = 2.0
    s[:, 3] = H  # upright: the centre projects onto the contact point
    rd = read_sensors(r, s)
    vals = np.unique(rd["camera_x"])
    np.testing.assert_allclose(np.diff(vals), r.camera_fov_x / r.camera_px_x, rtol=1e-9)
    assert np.max(np.abs(rd["camera_x"] - x)) <= r.camera_fov_x / r.camera_px_x / 2 + 1e-12
    assert len(np.unique(rd["camera_y"])) == 1
    s[:, 1] = np.linspace(0.0, 1.0, x.size)
    vy = np.unique(read_sensors(r, s)["camera_y"])
    np.testing.assert_allclose(np.diff(vy), r.camera_fov_y / r.camera_px_y, rtol=1e-9)
    # outside the field of view: no fix
    s[:, 0] = r.camera_x0 + r.camera_fov_x + 0.1
    assert not read_sensors(r, s)["camera_in_view"].any()
    # noise: about camera_noise pixels (plus the quantization residual, 1/12 px^2)
    rn = Realism.preset("paper")
    px = rn.camera_fov_x / rn.camera_px_x
    xs = 1.0 + np.linspace(0.0, 1.0, 50) * px
    s = np.zeros((xs.size, 8))
    s[:, 0] = xs
    s[:, 1] = 2.0
    s[:, 3] = H
    with np.errstate(over="ignore"):
        err = np.concatenate([read_sensors(rn, s, k=k)["camera_x"] - xs for k in range(400)])
    assert err.std() / px == pytest.approx(math.sqrt(1.0 + 1 / 12), rel=0.05)


def _observe_run(realism, states, Tc=1e-3, seed=7):
    """Call the robot's observe kernel along a scripted true-state sequence."""
    r = build_robot("torque", realism)
    hp = r.hp[:, None]
    em = np.zeros((N_EM, 1))
    sh = np.zeros((8, 1))
    sd = np.array([seed], dtype=np.uint64)
    out = []
    with np.errstate(all="ignore"):
        for k, s in enumerate(states):
            r.observe(k * Tc, k, np.asarray(s, dtype=float)[:, None], hp, sd, em, sh)
            out.append(sh[:, 0].copy())
    return np.array(out)


@pytest.mark.parametrize("Tc, latency, rate", [(1e-3, 0.06, 25.0), (2e-3, 0.035, 10.0),
                                              (1e-3, 0.0, 50.0)])
def test_camera_latency_delays_the_fix_by_the_right_number_of_samples(Tc, latency, rate):
    """The robot is still (dead reckoning sees nothing) and is moved at sample k0: the
    estimate changes exactly at (first frame exposed at or after k0) + latency."""
    r = Realism.from_values("ideal", {"estimator": True, "camera": True, "camera_noise": 0.0,
                                      "est_camera_gain": 1.0, "camera_latency": latency,
                                      "camera_rate": rate})
    n, k0 = 400, 130
    states = [[1.0 if k < k0 else 1.5, 2.0, 0, H, 0, 0, 0, 0] for k in range(n)]
    x = _observe_run(r, states, Tc)[:, 0]
    changes = np.flatnonzero(np.diff(x)) + 1
    frame_k = [k for k in range(n) if math.floor(k * Tc * rate + 1e-9) >
               math.floor((k - 1) * Tc * rate + 1e-9)]
    lag = math.ceil(latency / Tc - 1e-9)
    # the first fix (frame 0, exposed at k = 0; 1.0 m is not a pixel centre) after lag
    assert np.all(x[:lag] == 1.0) and x[lag] != 1.0
    # the move is seen by the first frame exposed at or after k0, lag samples later
    exp_k = min(k for k in frame_k if k >= k0)
    assert [c for c in changes if c >= k0][0] == exp_k + lag
    assert x[-1] == pytest.approx(1.5, abs=r.camera_fov_x / r.camera_px_x / 2)


def test_camera_buffer_limit():
    with pytest.raises(ValueError):
        Realism(camera_rate=100.0, camera_latency=(CAM_BUF - 1) / 100.0)


def test_estimator_off_is_the_exact_state_and_sensor_switches():
    rng = np.random.default_rng(2)
    states = rng.normal(size=(50, 8))
    states[:, 3] = H + 0.1 * states[:, 3]
    sh = _observe_run(Realism.preset("paper").model_copy(update={"estimator": False}), states)
    np.testing.assert_array_equal(sh, states)
    # estimator on, every sensor ideal: close to the state (filters only)
    t = np.arange(300) * 1e-3
    traj = np.zeros((300, 8))
    traj[:, 3] = H + 0.05 * np.sin(3 * t)
    traj[:, 6] = 0.15 * np.cos(3 * t)
    traj[:, 5] = 0.4
    traj[:, 2] = 0.4 * t
    traj[:, 7] = 5.0
    traj[:, 4] = 5.0 * t
    traj[:, 0] = np.cumsum(P.R * 5.0 * np.cos(traj[:, 2])) * 1e-3
    traj[:, 1] = np.cumsum(P.R * 5.0 * np.sin(traj[:, 2])) * 1e-3
    est = _observe_run(Realism(estimator=True), traj)
    err = np.abs(est - traj).max(0)
    assert err[3] < 1e-4 and err[6] < 1e-4 and err[5] < 1e-3 and err[7] < 1e-6
    assert err[0] == 0.0 and err[1] == 0.0  # camera off: exact position


# ---------------------------------------------------------------------- actuators
class StepGains(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    ua: float = 0.0
    ug: float = 0.0


def _step_law(t, s, pc, g, ref, cs, u):
    u[0] = g[0] + 0.0 * s[0]
    u[1] = g[1] + 0.0 * s[0]


def _step_init(s, pc, g, ref, cs):
    cs[0] = 0.0 * s[0]


STEP = Controller(task="test", name="step", plant="velocity", gains=StepGains, law=_step_law,
                  init=_step_init)


@pytest.mark.parametrize("channel, w", [("alpha_dot", 20.0), ("gamma_dot", 40.0)])
def test_inner_velocity_loop_tracks_a_step_with_the_set_bandwidth(channel, w):
    """Upright, one channel stepped: the loop is linear there (M diagonal, N = 0), and the
    rate follows the PI closed loop with its double pole at -w/2:
    r(t) = 1 - e^(-w t/2) (1 - w t/2): 63 % at 0.866/w, 13.5 % overshoot."""
    r = build_robot("velocity", Realism.from_values("ideal", {
        "actuators": True, "act_torque_lag": 0.0, "act_steer_bandwidth": w,
        "act_drive_bandwidth": w, "act_drive_torque_max": 100.0}))
    g = StepGains(ua=1.0) if channel == "alpha_dot" else StepGains(ug=2.0)
    target = g.ua + g.ug
    res = simulate(STEP, np.array([0, 0, 0, H, 0, 0, 0, 0.0]), plant_params=P, gains=g,
                   robot=r, hw_params=r.hp, duration=0.4, record_period=1e-3, engine="numpy")
    t = res.t
    a = w / 2
    np.testing.assert_allclose(res[channel], target * (1 - np.exp(-a * t) * (1 - a * t)),
                               atol=1e-8 * target)
    t63 = t[np.argmax(res[channel] >= 0.632 * target)]
    assert abs(t63 - 0.866 / w) <= 1.5e-3
    assert res[channel].max() / target == pytest.approx(1 + math.exp(-2), abs=1e-3)
    assert np.max(np.abs(res["beta"] - H)) < 1e-12


def test_torque_limits_and_lag():
    """The applied torque never exceeds the limit; the motor lag is first order."""
    pp = P.as_array()
    rz = Realism.from_values("ideal", {"actuators": True, "act_torque_lag": 0.0})
    hp = hp_vector(rz)
    # torque kind: on_sample saturates the command
    u = np.array([50.0, -50.0])
    K.on_sample_torque(0.0, np.zeros(10), u, hp)
    assert u[0] == rz.act_steer_torque_max and u[1] == -rz.act_drive_torque_max
    # velocity kind: a huge rate error gives exactly the limit torque (upright: M diagonal)
    s = np.array([0, 0, 0, H, 0, 0, 0, 0, 0, 0, 0, 0.0])
    ds = np.zeros(12)
    K.deriv_velocity_pi(pp, hp, s, np.array([100.0, -100.0]), ds)
    assert ds[5] * P.Ix == pytest.approx(rz.act_steer_torque_max, rel=1e-12)
    assert ds[7] * (P.Iz + P.m * P.R**2) == pytest.approx(-rz.act_drive_torque_max, rel=1e-12)
    assert ds[10] == 0.0 and ds[11] == 0.0  # anti-windup: no integration while saturated
    # with the lag: d tau/dt = (cmd - tau)/T and the plant sees tau
    rl = Realism.from_values("ideal", {"actuators": True, "act_torque_lag": 0.01})
    s10 = np.array([0, 0, 0, H, 0, 0, 0, 0, 0.5, -0.25])
    ds = np.zeros(10)
    K.deriv_torque(pp, hp_vector(rl), s10, np.array([1.5, 0.75]), ds)
    assert ds[8] == pytest.approx(100.0) and ds[9] == pytest.approx(100.0)
    assert ds[5] * P.Ix == pytest.approx(0.5, rel=1e-12)


def test_actuators_off_torque_deriv_is_the_model():
    rng = np.random.default_rng(0)
    pp = P.as_array()
    hp = hp_vector(Realism())
    for _ in range(20):
        s = rng.normal(size=10)
        s[3] = H + 0.3 * s[3]
        u = rng.normal(size=2)
        a, b = np.zeros(10), np.zeros(8)
        K.deriv_torque(pp, hp, s, u, a)
        torque_deriv_k(pp, s[:8], u, b)
        np.testing.assert_array_equal(a[:8], b)
        assert a[8] == 0.0 and a[9] == 0.0


# --------------------------------------------------------------------- disturbance
def test_push_changes_beta_dot_by_the_set_amount_once():
    r = Realism.from_values("ideal", {"push": True, "push_time": 0.5, "push_dbeta_dot": 0.3,
                                      "push_dalpha_dot": 0.2})
    hp = hp_vector(r)
    s = np.array([0, 0, 0, H + 0.1, 0, 0.5, -0.05, 7.0])
    for t0, hit in ((0.4995, True), (0.5, True), (0.499, False), (0.501, False)):
        x = s.copy()
        K.disturb(t0, t0 + 1e-3, x, hp)
        if hit:
            assert x[6] == s[6] + 0.3 and x[5] == s[5] + 0.2
            assert x[7] == pytest.approx(s[7] - math.cos(s[3]) * 0.2, rel=1e-15)
        else:
            np.testing.assert_array_equal(x, s)
    x = s.copy()
    K.disturb(0.499, 0.5, x, hp_vector(Realism()))  # push off
    np.testing.assert_array_equal(x, s)


def test_push_in_a_simulation():
    from gyrover.control import get_controller
    from gyrover.control.balance import steady_turn_gamma_dot

    c = get_controller("balance", "paper")
    b0 = H + 0.1
    s0 = np.array([0, 0, 0, b0, 0, 0.5, 0, steady_turn_gamma_dot(P, b0, 0.5)])
    kw = dict(plant_params=P, duration=0.3, record_period=1e-3, engine="numpy")
    r0 = build_robot("torque", Realism())
    r1 = build_robot("torque", Realism.from_values("ideal", {
        "push": True, "push_time": 0.2004, "push_dbeta_dot": 0.25}))
    a = simulate(c, s0, robot=r0, hw_params=r0.hp, **kw)
    b = simulate(c, s0, robot=r1, hw_params=r1.hp, **kw)
    i = int(np.argmin(np.abs(a.t - 0.201)))  # first row after the push's sample
    np.testing.assert_array_equal(a.data[:i], b.data[:i])
    assert b["beta_dot"][i] - a["beta_dot"][i] == pytest.approx(0.25, abs=1e-12)


# --------------------------------------------------------------------------- slope
def test_slope_forces_conserve_energy():
    """No input, no friction, on a slope: T + m g (height of the centre) is conserved."""
    th, psi = 0.2, 0.7
    r = Realism.from_values("ideal", {"slope": th, "slope_dir": psi})
    hp = hp_vector(r)
    pp = P.as_array()
    up = np.array([math.sin(th) * math.cos(psi), math.sin(th) * math.sin(psi), math.cos(th)])

    def energy(s):
        x, y, a, b = s[:4]
        M11 = P.Ix * math.sin(b) ** 2 + (P.Iz + P.m * P.R**2) * math.cos(b) ** 2
        M13 = (P.Iz + P.m * P.R**2) * math.cos(b)
        T = 0.5 * (M11 * s[5] ** 2 + 2 * M13 * s[5] * s[7] + P.M22 * s[6] ** 2
                   + (P.Iz + P.m * P.R**2) * s[7] ** 2)
        C = np.array([x + P.R * math.cos(b) * math.sin(a), y - P.R * math.cos(b) * math.cos(a),
                      P.R * math.sin(b)])
        return T + P.m * P.g * up @ C

    s = np.array([0, 0, 0.3, H + 0.05, 0, 1.5, 0.1, 8.0, 0, 0])
    e0 = energy(s)
    h = 1e-3
    k = [np.zeros(10) for _ in range(4)]
    for _ in range(1000):
        K.deriv_torque(pp, hp, s, np.zeros(2), k[0])
        K.deriv_torque(pp, hp, s + 0.5 * h * k[0], np.zeros(2), k[1])
        K.deriv_torque(pp, hp, s + 0.5 * h * k[1], np.zeros(2), k[2])
        K.deriv_torque(pp, hp, s + h * k[2], np.zeros(2), k[3])
        s = s + h / 6 * (k[0] + 2 * k[1] + 2 * k[2] + k[3])
    assert abs(energy(s) - e0) < 1e-8 * abs(e0)
    assert abs(s[0]) + abs(s[1]) > 0.5  # it did roll
    # and the tilt sensor reads the lean from the true vertical
    rd = read_sensors(r, np.array([0, 0, psi + H, H, 0, 0, 0, 0.0]))
    # heading across the slope with the spin axis pointing downhill: the plane normal
    # leans downhill, so the spin axis is th below the horizontal
    assert rd["tilt_lean"] == pytest.approx(H + th, abs=1e-12)


def _tracker_radius(wdt: float) -> float:
    # the error dynamics of the kernel itself, column by column (z = 0, dt = 1 ms), in the
    # scaled state (q, dt qd, dt^2 qdd), where they depend on w dt alone
    dt = 1e-3
    w = wdt / dt
    cols = []
    for e in np.eye(3):
        q, qd, qdd = K.tracker3_k(0.0, e[0], e[1] / dt, e[2] / dt**2, dt, 3 * w, 3 * w**2,
                                  w**3, False, 0.0)
        cols.append([float(q), float(qd) * dt, float(qdd) * dt**2])
    return float(max(abs(np.linalg.eigvals(np.array(cols).T))))


def test_the_tracker_bound_is_where_its_error_dynamics_turn_unstable():
    from gyrover.hardware.settings import TRACKER3_MAX_WDT

    assert _tracker_radius(0.3) < 0.85  # the default encoder tracker at 3 ms
    assert _tracker_radius(TRACKER3_MAX_WDT) < 1.0 < _tracker_radius(TRACKER3_MAX_WDT + 1e-3)


@pytest.mark.parametrize("args,key", [
    (["run", "balance", "--set", "realism=paper", "--set", "control_period=0.006"],
     "est_enc_bandwidth"),
    (["run", "balance", "--set", "realism=paper", "--set", "est_enc_bandwidth=200",
      "--set", "control_period=0.003"], "est_enc_bandwidth"),
    (["run", "stand", "--robot", "full", "--set", "realism=paper", "--set",
      "control_period=0.002"], "est_joint_bandwidth"),
])
def test_an_unstable_tracker_sampling_is_refused_with_one_line(args, key, capsys):
    # found by the Stand-v0 environment: at w dt = 0.6 the full robot's joint trackers grew
    # to 1e299; the disk's encoder tracker at 6 ms made balance/improved fall
    from gyrover.cli import main

    assert main(args) == 2
    err = capsys.readouterr().err
    assert key in err and "unstable" in err and len(err.strip().splitlines()) == 1


def test_at_6_ms_a_stable_tracker_keeps_the_robot_up(capsys):
    # the cause of the fall at 6 ms was the tracker: at 80 rad/s (w dt = 0.48) it stands
    import json

    from gyrover.cli import main

    assert main(["run", "balance", "--controller", "improved", "--set", "realism=paper",
                 "--set", "control_period=0.006",
                 "--set", "est_enc_bandwidth=80", "--set", "duration=5", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["end_reason"] == "duration"
