"""Hardware kernels: actuators, friction, sensors, estimator, disturbances.

Every function here is a :func:`gyrover._jit.kernel`: component-first arrays, numpy
ufuncs, arithmetic and :func:`gyrover._jit.where` only, so the numpy reference engine
and the compiled numba engine execute the same code. Branches on the settings are
``where`` selections on the hardware vector ``hp`` (layout: :mod:`.layout`); every
division is guarded (numba raises on a float division by zero).

Bit-exactness. Only correctly rounded operations (``+ - * /``, ``sqrt``, ``floor``,
``min``/``max``) and integer operations are used, the transcendental functions
(``sin``, ``cos``, ``exp``, ``acos``, the noise's ``log``) being gyrover's own
(:mod:`gyrover.elementary`), so every result, noise included, is identical in both
engines on every platform (docs/numerics.md).

Robot kernels (what :func:`gyrover.hardware.build_robot` puts in a
:class:`gyrover.sim.Robot`):

``deriv_torque``, ``on_sample_torque``
    torque kind: torque limits + friction compensation at the sample, first-order motor
    lag, friction eq. (29), slope, in the torque model eq. (1).
``deriv_velocity_pi``, ``on_sample_velocity_pi``
    velocity kind with actuators: rate limits, inner PI rate loops with torque limits
    and anti-windup, motor lag, friction and feed-forward compensation, eq. (1).
``deriv_velocity_instant``, ``on_sample_velocity_instant``
    velocity kind without actuator dynamics: eq. (18) (rates imposed at each sample),
    plus slope and lean friction on the beta row.
``observe``
    sensors and the state estimator.
``disturb``
    the lateral push.
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import overload

from .._jit import kernel, where
from .._rng import normal_k
from ..elementary import acos_k, cos_k, exp_k, sat_k, sin_k, sincos_k
from ..model import (
    SA,
    SAD,
    SB,
    SBD,
    SG,
    SGD,
    SX,
    SY,
    UA,
    UG,
    lean_acceleration_k,
    torque_deriv_k,
    velocity_deriv_k,
)
from ..params import P_G, P_IX, P_M, P_R
from .layout import (
    CAM_BUF,
    CAM_PENDING,
    CAM_SLOT,
    CAM_T,
    CAM_XR,
    CAM_YR,
    CAM_ZX,
    CAM_ZY,
    CH_BASE,
    CH_CAM_X,
    CH_CAM_Y,
    CH_GYRO_PITCH,
    CH_GYRO_ROLL,
    CH_GYRO_YAW,
    CH_TILT,
    E_ADOT,
    E_ALPHA,
    E_BETA,
    E_CAM0,
    E_CIDX,
    E_CX,
    E_CY,
    E_GAM,
    E_GAMD,
    E_GAMDD,
    E_GIDX,
    E_GX,
    E_GY,
    E_GZ,
    E_RBIAS,
    E_TIDX,
    E_TILT,
    E_TPREV,
    E_X,
    E_Y,
    H_CAM,
    H_CAM_LAT,
    H_CAM_NOISE,
    H_CAM_NX,
    H_CAM_NY,
    H_CAM_PX,
    H_CAM_PY,
    H_CAM_RATE,
    H_CAM_X0,
    H_CAM_Y0,
    H_COMP,
    H_ENC,
    H_ENC_CPR,
    H_EST,
    H_EST_CAMK,
    H_EST_KI,
    H_EST_KP,
    H_EST_L1,
    H_EST_L2,
    H_EST_L3,
    H_FRIC,
    H_FRIC_D,
    H_FRIC_EPS,
    H_FRIC_LEAN,
    H_GYRO,
    H_GYRO_BX,
    H_GYRO_BY,
    H_GYRO_BZ,
    H_GYRO_NOISE,
    H_GYRO_RATE,
    H_GYRO_RES,
    H_KI_A,
    H_KI_G,
    H_KP_A,
    H_KP_G,
    H_LAG,
    H_MUD_A,
    H_MUD_B,
    H_MUD_G,
    H_MUS_A,
    H_MUS_B,
    H_MUS_G,
    H_MUV_A,
    H_MUV_B,
    H_MUV_G,
    H_PUSH,
    H_PUSH_DAD,
    H_PUSH_DBD,
    H_PUSH_T,
    H_R,
    H_RMAX_A,
    H_RMAX_G,
    H_SLOPE,
    H_SLOPE_DIR,
    H_TILT,
    H_TILT_BIAS,
    H_TILT_NOISE,
    H_TILT_RATE,
    H_TILT_RES,
    H_TMAX_A,
    H_TMAX_G,
    S_INT_A,
    S_INT_G,
    S_TAU_A,
    S_TAU_G,
    TRACKER3_MAX_WDT,
)

TWO_PI = 2.0 * np.pi
#: tolerance on sample times when comparing with sensor periods and latencies [s, frames]
T_EPS = 1e-9


# ---------------------------------------------------------------------- primitives
@kernel
def smooth_sign_k(x, eps):
    """sgn(x) smoothed: ``x / sqrt(x^2 + eps^2)`` (odd, slope 1/eps at 0, -> +-1).

    Algebraic rather than tanh so that numpy and numba agree bit for bit.
    """
    return x / np.sqrt(x * x + eps * eps)


@kernel
def friction_k(qd, mu_v, mu_d, mu_s, D, eps):
    """Joint friction of eq. (29) for one coordinate, with sgn smoothed over ``eps``::

        F = mu_v qd + (mu_d + (mu_s - mu_d) exp(-|qd| / D)) sgn_eps(qd)
    """
    return mu_v * qd + (mu_d + (mu_s - mu_d) * exp_k(-np.abs(qd) / D)) * smooth_sign_k(qd, eps)


@kernel
def noise_k(seed, k, channel):
    """Unit-variance, zero-mean Gaussian noise draw for sample ``k`` on ``channel``.

    :func:`gyrover._rng.normal_k` (Philox-4x32-10 and Box-Muller) on channel
    ``CH_BASE + channel``: only integer and correctly rounded float operations, so it is
    the same bit for bit in numpy and numba on every platform, and it vectorises.
    """
    return normal_k(seed, k, CH_BASE + channel)


def noise_when_k(need, seed, k, channel):
    """:func:`noise_k` where ``need``; elsewhere a number the caller discards.

    A sensor draws noise only when it takes a reading, and the observer selects the
    reading with ``where`` only then. numpy draws for every run (the rows not needed are
    discarded); compiled on one run (``need`` a bool) the draw is skipped when not
    needed (a tilt sensor at 100 Hz, a camera at 25 Hz, a 1 kHz loop: 90 % and 97.5 %
    of the draws), and the selected values are the same bits.
    """
    return noise_k(seed, k, channel)


@overload(noise_when_k)
def _noise_when_nb(need, seed, k, channel):
    if isinstance(need, types.Boolean):
        def impl(need, seed, k, channel):
            if need:
                return noise_k(seed, k, channel)
            return 0.0

        return impl
    return lambda need, seed, k, channel: noise_k(seed, k, channel)


@kernel
def quantize_k(x, q):
    """x rounded to the nearest multiple of q (q = 0: x unchanged)."""
    qs = where(q > 0.0, q, 1.0)
    return where(q > 0.0, np.floor(x / qs + 0.5) * qs, x)


@kernel
def fresh_k(t, rate, last_index, first):
    """Whether a sensor of ``rate`` [Hz] delivers a new reading at time t, and its index.

    A sensor of rate f takes reading j at the first control sample with t >= j / f and
    holds it until the next; ``rate = 0`` means a reading at every control sample.
    """
    idx = np.floor(t * rate + T_EPS)
    fresh = first | (rate <= 0.0) | (idx > last_index)
    return fresh, where(fresh, idx, last_index)


# -------------------------------------------------------------------- plant pieces
@kernel
def slope_forces_k(pp, alpha, beta, slope, slope_dir):
    """Extra generalized forces (Q_alpha, Q_beta, Q_gamma) of gravity on a plane slope.

    The plane rises by ``slope`` along the in-plane azimuth ``slope_dir``; with
    ``a = alpha - slope_dir`` the gravity forces for the speeds (alpha_dot, beta_dot,
    gamma_dot) are ``-m g R (sin th cb ca, cos th cb - sin th sb sa, sin th ca)``; the flat
    term ``-m g R cb`` is already in N2, so this returns the difference (all zero on the
    flat, exactly).
    """
    m, R, g = pp[P_M], pp[P_R], pp[P_G]
    mgR = m * g * R
    st, ct = sincos_k(slope)
    a = alpha - slope_dir
    sa, ca = sincos_k(a)
    sb, cb = sincos_k(beta)
    return -mgR * st * cb * ca, -mgR * (ct - 1.0) * cb + mgR * st * sb * sa, -mgR * st * ca


@kernel
def joint_friction_k(hp, ad, bd, gd):
    """Friction (F_alpha, F_beta, F_gamma) of eq. (29) as it acts in the plant.

    Zero (exactly) when friction is off; the beta entry only with ``friction_lean``.
    """
    D, eps = hp[H_FRIC_D], hp[H_FRIC_EPS]
    on = hp[H_FRIC]
    fa = on * friction_k(ad, hp[H_MUV_A], hp[H_MUD_A], hp[H_MUS_A], D, eps)
    fb = on * hp[H_FRIC_LEAN] * friction_k(bd, hp[H_MUV_B], hp[H_MUD_B], hp[H_MUS_B], D, eps)
    fg = on * friction_k(gd, hp[H_MUV_G], hp[H_MUD_G], hp[H_MUS_G], D, eps)
    return fa, fb, fg


@kernel
def friction_model_k(hp, ad, gd):
    """The controller's friction estimate (eq. 29, alpha and gamma) for compensation."""
    D, eps = hp[H_FRIC_D], hp[H_FRIC_EPS]
    fa = friction_k(ad, hp[H_MUV_A], hp[H_MUD_A], hp[H_MUS_A], D, eps)
    fg = friction_k(gd, hp[H_MUV_G], hp[H_MUD_G], hp[H_MUS_G], D, eps)
    return fa, fg


@kernel
def plant_deriv_k(pp, hp, s, ta, tg, ds):
    """ds[0:8] of eq. (1) + contact kinematics eq. (17) under motor torques (ta, tg), with
    friction and slope: :func:`gyrover.model.torque_deriv_k` itself, given the net joint
    torques (a tuple serves as its input vector in both engines), plus the beta-row
    terms. With friction and slope off the added terms are exact zeros, so this is
    ``torque_deriv_k(pp, s, (ta, tg), ds)`` to the last bit."""
    fa, fb, fg = joint_friction_k(hp, s[SAD], s[SBD], s[SGD])
    qa, qb, qg = slope_forces_k(pp, s[SA], s[SB], hp[H_SLOPE], hp[H_SLOPE_DIR])
    torque_deriv_k(pp, s, (ta - fa + qa, tg - fg + qg), ds)
    M22 = pp[P_IX] + pp[P_M] * pp[P_R] * pp[P_R]
    ds[SBD] = ds[SBD] + (qb - fb) / M22


@kernel
def lag_k(hp, cmd, state):
    """(applied torque, d state/dt) of the first-order motor lag (lag = 0: cmd at once)."""
    lag = hp[H_LAG]
    on = lag > 0.0
    ls = where(on, lag, 1.0)
    return where(on, state, cmd), where(on, (cmd - state) / ls, 0.0 * state)


# ------------------------------------------------------------------ robot: torque kind
@kernel
def on_sample_torque(t, s, u, hp):
    """Torque kind, at each sample: add the friction compensation (eq. 29 at the joint
    rates of this sample) to the law's torques and saturate at the motor limits."""
    fa, fg = friction_model_k(hp, s[SAD], s[SGD])
    c = hp[H_COMP]
    u[UA] = sat_k(u[UA] + c * fa, hp[H_TMAX_A])
    u[UG] = sat_k(u[UG] + c * fg, hp[H_TMAX_G])


@kernel
def deriv_torque(pp, hp, s, u, ds):
    """Torque kind: the held command through the motor lag into eq. (1) with friction."""
    ta, dta = lag_k(hp, u[UA], s[S_TAU_A])
    tg, dtg = lag_k(hp, u[UG], s[S_TAU_G])
    plant_deriv_k(pp, hp, s, ta, tg, ds)
    ds[S_TAU_A] = dta
    ds[S_TAU_G] = dtg


# ---------------------------------------------------------------- robot: velocity kind
@kernel
def on_sample_velocity_pi(t, s, u, hp):
    """Velocity kind with actuators: the rate commands are limited; the loops run in deriv."""
    u[UA] = sat_k(u[UA], hp[H_RMAX_A])
    u[UG] = sat_k(u[UG], hp[H_RMAX_G])


@kernel
def pi_loop_k(err, integral, kp, ki, ff, tmax):
    """Inner PI rate loop: (saturated torque command, d integral/dt) with anti-windup
    (the integral stops while the command is saturated in the direction of the error)."""
    raw = kp * err + ki * integral + ff
    wind = ((raw > tmax) & (err > 0.0)) | ((raw < -tmax) & (err < 0.0))
    return sat_k(raw, tmax), where(wind, 0.0 * err, err)


@kernel
def deriv_velocity_pi(pp, hp, s, u, ds):
    """Velocity kind with actuators: PI loops on alpha_dot and gamma_dot drive the
    torque model eq. (1) (with motor lag, friction and feed-forward compensation
    ``friction_comp * F(u)`` at the commanded rates)."""
    fa, fg = friction_model_k(hp, u[UA], u[UG])
    c = hp[H_COMP]
    ca, dia = pi_loop_k(u[UA] - s[SAD], s[S_INT_A], hp[H_KP_A], hp[H_KI_A], c * fa, hp[H_TMAX_A])
    cg, dig = pi_loop_k(u[UG] - s[SGD], s[S_INT_G], hp[H_KP_G], hp[H_KI_G], c * fg, hp[H_TMAX_G])
    ta, dta = lag_k(hp, ca, s[S_TAU_A])
    tg, dtg = lag_k(hp, cg, s[S_TAU_G])
    plant_deriv_k(pp, hp, s, ta, tg, ds)
    ds[S_TAU_A] = dta
    ds[S_TAU_G] = dtg
    ds[S_INT_A] = dia
    ds[S_INT_G] = dig


@kernel
def on_sample_velocity_instant(t, s, u, hp):
    """Velocity kind without actuator dynamics: eq. (18), the rates are the commands."""
    u[UA] = sat_k(u[UA], hp[H_RMAX_A])
    u[UG] = sat_k(u[UG], hp[H_RMAX_G])
    s[SAD] = u[UA]
    s[SGD] = u[UG]


@kernel
def deriv_velocity_instant(pp, hp, s, u, ds):
    """Eq. (18) (:func:`gyrover.model.velocity_deriv_k`), plus slope and lean friction
    on the beta row (both exactly zero when off)."""
    velocity_deriv_k(pp, s, u, ds)
    fa, fb, fg = joint_friction_k(hp, s[SAD], s[SBD], s[SGD])
    qa, qb, qg = slope_forces_k(pp, s[SA], s[SB], hp[H_SLOPE], hp[H_SLOPE_DIR])
    M22 = pp[P_IX] + pp[P_M] * pp[P_R] * pp[P_R]
    ds[SBD] = ds[SBD] + (qb - fb) / M22


# ----------------------------------------------------------------------- disturbance
@kernel
def disturb(t0, t1, s, hp):
    """Lateral push: once, when ``push_time`` is in [t0, t1), beta_dot += push_dbeta_dot
    (a lateral impulse at the centre, P = M22 dbd / (R sin b)); and a yaw impulse giving
    alpha_dot += push_dalpha_dot, gamma_dot -= cos(beta) push_dalpha_dot (the change of
    (alpha_dot, gamma_dot) that M^-1 gives for a pure alpha impulse: M13 / M33 = cos b)."""
    pt = hp[H_PUSH_T]
    hit = (hp[H_PUSH] > 0.5) & (pt >= t0) & (pt < t1)
    dad = where(hit, hp[H_PUSH_DAD], 0.0)
    s[SBD] = s[SBD] + where(hit, hp[H_PUSH_DBD], 0.0)
    s[SGD] = s[SGD] - dad * cos_k(s[SB])
    s[SAD] = s[SAD] + dad


# --------------------------------------------------------------------------- sensors
@kernel
def gyro_true_k(s):
    """True body rates of the lean frame L: (yaw about L.z, roll about L.x, pitch about L.y).

    The body (the robot's internal mechanism, which does not spin with the wheel) turns
    with ``alpha_dot Z - beta_dot A.x``; with ``Z = sin b L.z + cos b L.y`` the yaw gyro
    reads ``alpha_dot sin b``, the pitch axis ``alpha_dot cos b``, and the roll gyro
    (mounted so that it reads +beta_dot) ``beta_dot``.
    """
    sb, cb = sincos_k(s[SB])
    return s[SAD] * sb, s[SBD], s[SAD] * cb


@kernel
def reading_k(need, true, bias, noise, res, seed, k, channel):
    """One reading of a gyro or tilt sensor: ``true`` + bias + noise, quantized to the
    resolution; computed to be kept only where ``need`` (see :func:`noise_when_k`)."""
    return quantize_k(true + bias + noise * noise_when_k(need, seed, k, channel), res)


@kernel
def gyro_reading_k(true_rate, bias, noise, res, seed, k, channel):
    """One gyro reading: true rate + bias + noise, quantized to the resolution."""
    return reading_k(True, true_rate, bias, noise, res, seed, k, channel)


@kernel
def tilt_true_k(s, slope, slope_dir):
    """Lean the tilt sensor sees: the angle from the true vertical to the spin axis.

    On the flat this is beta; on a slope, ``arccos(cos th cos b - sin th sin b sin a)``
    with ``a = alpha - slope_dir`` (the sensor knows gravity, not the ground plane).
    """
    st, ct = sincos_k(slope)
    sb, cb = sincos_k(s[SB])
    c = ct * cb - st * sb * sin_k(s[SA] - slope_dir)
    c = np.minimum(np.maximum(c, -1.0), 1.0)
    return where(slope != 0.0, acos_k(c), s[SB])


@kernel
def tilt_reading_k(true_lean, bias, noise, res, seed, k, channel):
    """One tilt-sensor reading: lean + bias + noise, quantized to the resolution."""
    return reading_k(True, true_lean, bias, noise, res, seed, k, channel)


@kernel
def encoder_reading_k(angle, cpr):
    """Incremental encoder of ``cpr`` counts per revolution: the angle of the last count
    passed (``floor(angle cpr / 2 pi) 2 pi / cpr``)."""
    q = TWO_PI / cpr
    return np.floor(angle / q) * q


@kernel
def camera_reading_k(X, Y, hp, seed, k):
    """Calibrated overhead camera (Sec. 7.2): pixel of the wheel centre's ground
    projection (X, Y), with ``camera_noise`` px of centroid noise, mapped back to the
    ground at the pixel centre. Returns (x, y, in_view)."""
    return camera_frame_k(True, X, Y, hp, seed, k)


@kernel
def camera_frame_k(need, X, Y, hp, seed, k):
    """:func:`camera_reading_k`, to be kept only where ``need`` (an exposure; see
    :func:`noise_when_k`)."""
    x0, y0, px, py = hp[H_CAM_X0], hp[H_CAM_Y0], hp[H_CAM_PX], hp[H_CAM_PY]
    nz = hp[H_CAM_NOISE]
    ix = np.floor((X - x0) / px + nz * noise_when_k(need, seed, k, CH_CAM_X))
    iy = np.floor((Y - y0) / py + nz * noise_when_k(need, seed, k, CH_CAM_Y))
    inside = (ix >= 0.0) & (ix < hp[H_CAM_NX]) & (iy >= 0.0) & (iy < hp[H_CAM_NY])
    return x0 + (ix + 0.5) * px, y0 + (iy + 0.5) * py, inside


# ------------------------------------------------------------------------- estimator
@kernel
def tracker3_k(z, q, qd, qdd, dt, l1, l2, l3, first, qd0):
    """One step of the third-order tracking observer of an encoder angle ``z``.

    States (q, qd, qdd) predicted over dt, corrected by the residual with the gains
    ``est_l1, est_l2, est_l3`` of ``hp`` (a triple pole at -est_enc_bandwidth, no lag
    error at constant acceleration). At the first sample it starts at (z, qd0, 0).
    Returns the new (q, qd, qdd). The wheel's gamma tracker of :func:`observe`, and the
    full robot's joint trackers (:func:`gyrover.full.robot.observe_full_hw`).
    """
    pred = q + dt * qd + 0.5 * dt * dt * qdd
    r = z - pred
    q_new = where(first, z, pred + dt * l1 * r)
    qd_new = where(first, qd0, qd + dt * qdd + dt * l2 * r)
    qdd_new = where(first, 0.0 * qdd, qdd + dt * l3 * r)
    return q_new, qd_new, qdd_new


@kernel
def tracker3_gap_k(k, dt, l1):
    """Whether an update ``dt`` after the last is a *gap* for a :func:`tracker3_k` of gain
    ``l1 = 3 w``: at least its stable step (``w dt >=`` :data:`TRACKER3_MAX_WDT`: samples
    were missed, a sensor dropout), never at the first sample."""
    return (k != 0) & (dt * l1 >= 3.0 * TRACKER3_MAX_WDT)


@kernel
def tracker3_restart_k(gap, z, q_prev, dt, q, qd, qdd):
    """(q, qd, qdd) of a tracker after a gap: the reading ``z``, the mean rate over the
    gap from the previous estimate ``q_prev``, no acceleration; the tracker's own step
    ``(q, qd, qdd)`` where there is no gap."""
    dtg = where(gap, dt, 1.0)  # no division by zero where no gap
    return where(gap, z, q), where(gap, (z - q_prev) / dtg, qd), where(gap, 0.0 * qdd, qdd)


@kernel
def observe(t, k, s, hp, seed, em, sh):
    """Sensors and state estimator at control sample ``k`` (time t).

    Writes the controller's estimate ``sh`` = (x, y, alpha, beta, gamma, alpha_dot,
    beta_dot, gamma_dot) and updates the memory ``em`` (layout in :mod:`.layout`). With
    ``estimator`` off, ``sh`` is the true state exactly. A sensor switched off reads the
    exact value at every sample; the estimator runs the same way.

    * beta, beta_dot: complementary filter of the tilt sensor and the roll gyro, with the
      roll-gyro bias estimated (gains kp = 2 wc, ki = wc^2);
      ``beta_dot = roll gyro - estimated bias``.
    * alpha_dot: projection of the body rates on the vertical,
      ``yaw sin(beta_hat) + pitch cos(beta_hat)``; alpha: its trapezoidal integral (no
      absolute heading reference).
    * gamma, gamma_dot: third-order tracking observer on the encoder angle (states gamma,
      gamma_dot, gamma_ddot; gains l1 = 3 we, l2 = 3 we^2, l3 = we^3: a triple pole at
      -we, no lag error at constant acceleration).
    * x, y: dead reckoning with eq. (17) (trapezoidal), corrected by each camera frame
      when it arrives (after the latency) with gain ``est_camera_gain``; the innovation
      is taken against the estimate at the frame's exposure time.
    * A *gap* (the time since the last update at least the encoder tracker's stable
      step, :data:`TRACKER3_MAX_WDT` / est_enc_bandwidth: samples were missed) restarts
      the filters from the readings instead of stepping them over the gap: beta from the
      tilt sensor (the roll-gyro bias estimate kept), gamma from the encoder and
      gamma_dot as its mean rate over the gap. Stepped over a 0.3 s gap, the filter put
      the live robot's lean estimate 0.15 rad off the truth and it fell
      (docs/system.md). A scenario's control period is always below that step, so an
      offline run never takes this branch.
    """
    first = k == 0
    dt = where(first, 0.0, t - em[E_TPREV])
    # a gap: an update longer than the encoder tracker's stable step (samples missed, a
    # sensor dropout; a scenario's control period is below it): the filters restart from
    # the readings, not the truth (the gyro-bias estimate is kept)
    gap = tracker3_gap_k(k, dt, hp[H_EST_L1])
    R = hp[H_R]

    # --- gyros (yaw, roll, pitch), sampled at gyro_rate and held
    wz_t, wx_t, wy_t = gyro_true_k(s)
    g_on = hp[H_GYRO] > 0.5
    nz, res = hp[H_GYRO_NOISE], hp[H_GYRO_RES]
    g_fresh, g_idx = fresh_k(t, hp[H_GYRO_RATE], em[E_GIDX], first)
    em[E_GIDX] = g_idx
    em[E_GZ] = where(g_fresh, reading_k(g_fresh, wz_t, hp[H_GYRO_BZ], nz, res, seed, k,
                                        CH_GYRO_YAW), em[E_GZ])
    em[E_GX] = where(g_fresh, reading_k(g_fresh, wx_t, hp[H_GYRO_BX], nz, res, seed, k,
                                        CH_GYRO_ROLL), em[E_GX])
    em[E_GY] = where(g_fresh, reading_k(g_fresh, wy_t, hp[H_GYRO_BY], nz, res, seed, k,
                                        CH_GYRO_PITCH), em[E_GY])
    wz = where(g_on, em[E_GZ], wz_t)
    wx = where(g_on, em[E_GX], wx_t)
    wy = where(g_on, em[E_GY], wy_t)

    # --- tilt sensor (lean), sampled at tilt_rate and held
    lean_t = tilt_true_k(s, hp[H_SLOPE], hp[H_SLOPE_DIR])
    t_fresh, t_idx = fresh_k(t, hp[H_TILT_RATE], em[E_TIDX], first)
    em[E_TIDX] = t_idx
    em[E_TILT] = where(t_fresh, reading_k(t_fresh, lean_t, hp[H_TILT_BIAS], hp[H_TILT_NOISE],
                                          hp[H_TILT_RES], seed, k, CH_TILT), em[E_TILT])
    zb = where(hp[H_TILT] > 0.5, em[E_TILT], s[SB])

    # --- wheel encoder (every sample)
    zg = where(hp[H_ENC] > 0.5, encoder_reading_k(s[SG], hp[H_ENC_CPR]), s[SG])

    # --- encoder tracker (third order): gamma, gamma_dot, gamma_ddot
    gd_prev = em[E_GAMD]
    gam, gamd, gdd = tracker3_k(zg, em[E_GAM], gd_prev, em[E_GAMDD], dt, hp[H_EST_L1],
                                hp[H_EST_L2], hp[H_EST_L3], first, s[SGD])
    gam, gamd, gdd = tracker3_restart_k(gap, zg, em[E_GAM], dt, gam, gamd, gdd)

    # --- complementary filter: beta, beta_dot
    b_prev = em[E_BETA]
    bias = em[E_RBIAS]
    innov = zb - b_prev
    beta = where(first | gap, zb, b_prev + dt * (wx - bias + hp[H_EST_KP] * innov))
    bias = where(first, 0.0 * bias, where(gap, bias, bias - dt * hp[H_EST_KI] * innov))
    bdot = wx - bias

    # --- heading rate and heading
    sbe, cbe = sincos_k(beta)
    adot = wz * sbe + wy * cbe
    a_prev = em[E_ALPHA]
    alpha = where(first, s[SA], a_prev + 0.5 * dt * (em[E_ADOT] + adot))

    # --- dead reckoning of the contact point, eq. (17)
    sap, cap = sincos_k(a_prev)
    sal, cal = sincos_k(alpha)
    vx0 = R * gd_prev * cap
    vy0 = R * gd_prev * sap
    x = where(first, s[SX], em[E_X] + 0.5 * dt * (vx0 + R * gamd * cal))
    y = where(first, s[SY], em[E_Y] + 0.5 * dt * (vy0 + R * gamd * sal))

    # --- camera: expose a frame at camera_rate, deliver it camera_latency later
    crate = hp[H_CAM_RATE]
    c_idx = np.floor(t * crate + T_EPS)
    expose = (crate > 0.0) & (first | (c_idx > em[E_CIDX]))
    em[E_CIDX] = where(expose, c_idx, em[E_CIDX])
    cb_t = cos_k(s[SB])
    sa_t, ca_t = sincos_k(s[SA])
    Xc = s[SX] + R * sa_t * cb_t
    Yc = s[SY] - R * ca_t * cb_t
    zx, zy, inside = camera_frame_k(expose, Xc, Yc, hp, seed, k)
    zx = zx - R * sal * cbe  # centre projection -> contact point (estimated pose)
    zy = zy + R * cal * cbe
    slot = c_idx - CAM_BUF * np.floor(c_idx / CAM_BUF)
    cx, cy = em[E_CX], em[E_CY]
    for j in range(CAM_BUF):
        o = E_CAM0 + CAM_SLOT * j
        w = expose & (slot == j)
        em[o + CAM_ZX] = where(w, zx, em[o + CAM_ZX])
        em[o + CAM_ZY] = where(w, zy, em[o + CAM_ZY])
        em[o + CAM_XR] = where(w, x - cx, em[o + CAM_XR])
        em[o + CAM_YR] = where(w, y - cy, em[o + CAM_YR])
        em[o + CAM_T] = where(w, t, em[o + CAM_T])
        em[o + CAM_PENDING] = where(w, where(inside, 1.0, 0.0), em[o + CAM_PENDING])
    gain = hp[H_EST_CAMK]
    lat = hp[H_CAM_LAT]
    for j in range(CAM_BUF):
        o = E_CAM0 + CAM_SLOT * j
        due = (em[o + CAM_PENDING] > 0.5) & (t >= em[o + CAM_T] + lat - T_EPS)
        dx = where(due, gain * (em[o + CAM_ZX] - (em[o + CAM_XR] + cx)), 0.0 * x)
        dy = where(due, gain * (em[o + CAM_ZY] - (em[o + CAM_YR] + cy)), 0.0 * y)
        x = x + dx
        y = y + dy
        cx = cx + dx
        cy = cy + dy
        em[o + CAM_PENDING] = where(due, 0.0, em[o + CAM_PENDING])
    em[E_CX] = cx
    em[E_CY] = cy
    c_on = hp[H_CAM] > 0.5
    x = where(c_on, x, s[SX])
    y = where(c_on, y, s[SY])

    # --- memory and output
    em[E_TPREV] = t + 0.0 * x
    em[E_GAM] = gam
    em[E_GAMD] = gamd
    em[E_GAMDD] = gdd
    em[E_BETA] = beta
    em[E_RBIAS] = bias
    em[E_ALPHA] = alpha
    em[E_ADOT] = adot
    em[E_X] = x
    em[E_Y] = y
    on = hp[H_EST] > 0.5
    sh[SX] = where(on, x, s[SX])
    sh[SY] = where(on, y, s[SY])
    sh[SA] = where(on, alpha, s[SA])
    sh[SB] = where(on, beta, s[SB])
    sh[SG] = where(on, gam, s[SG])
    sh[SAD] = where(on, adot, s[SAD])
    sh[SBD] = where(on, bdot, s[SBD])
    sh[SGD] = where(on, gamd, s[SGD])


# --------------------------------------------------------------- inspection helpers
@kernel
def accelerometer_true_k(pp, s, slope, slope_dir):
    """Specific force along the spin axis L.y at the wheel centre [m/s^2] (the lateral
    accelerometer). With v_C = R((ad cb + gd) L.x + bd L.y) and the frame rate
    ``ad Z - bd A.x``: ``f_y = R bdd + R ad sb (ad cb + gd) + g (up . L.y)``, where bdd
    is the model's lean acceleration (it does not depend on the torques)."""
    R, g = pp[P_R], pp[P_G]
    sb, cb = sincos_k(s[SB])
    qa, qb, qg = slope_forces_k(pp, s[SA], s[SB], slope, slope_dir)
    M22 = pp[P_IX] + pp[P_M] * pp[P_R] * pp[P_R]
    bdd = lean_acceleration_k(pp, s[SB], s[SAD], s[SGD]) + qb / M22
    up_y = cos_k(slope) * cb - sin_k(slope) * sb * sin_k(s[SA] - slope_dir)
    return R * bdd + R * s[SAD] * sb * (s[SAD] * cb + s[SGD]) + g * up_y
