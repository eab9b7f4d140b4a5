"""The full robot as a :class:`gyrover.sim.Robot`: plant, motors and on-board loops.

Full state (:data:`STATE_NAMES`, :data:`N_STATE` components): the 14 mechanical states of
:data:`gyrover.full.model.FULL_STATE_NAMES`, the held motor commands ``tau_d``
(drive) and ``tau_t`` (tilt) written by the on-board loop at every control sample, the
two references of the tracking loop and the four states of the model-following loop's
reference disk. The
spin motor is an analogue speed servo inside ``deriv``: ``tau_s = clip(spin_gain
(flywheel_rate - gamma_a_dot), spin_torque_max)``.

Hardware vector ``hp`` (:data:`HP_NAMES`): the 14 kernel parameters first (so ``hp``
*is* the plant's parameter vector for the generated kernels), then motors, loop gains
and the standstill LQR gain (``K``, 2 x 9, on the deviations of :data:`LQR_STATES`).

On-board loops (``on_sample`` kernels), one per way of driving the robot:

* :func:`onboard_none`: no tilt or drive torque (``--controller none``);
* :func:`onboard_lqr`: standstill balance, ``(tau_d, tau_t) = -K dx``;
* :func:`onboard_nonlinear`: standstill balance by a nonlinear law (see its docstring);
* :func:`onboard_torque`: realises the disk model's torques (u1, u2) of eq. (1): u1, a
  torque about the vertical, by the tilt's gyroscopic reaction ``-h beta_a_dot
  cos(beta_a)`` (a tilt-rate command and a tilt-rate servo); u2 by the drive motor;
* :func:`onboard_velocity`: realises the rate commands of eq. (18) with yaw-rate and
  wheel-rate loops feeding :func:`onboard_torque`'s realisation.

The controller sees the disk's 8 states (``observe``), exact; with ``h_comp = 1`` the
wheel rate it sees is ``gamma_dot + h / (Iz + m R^2)`` (the flywheel's momentum
accounted for in the disk laws).

With a realism (:func:`build_full_robot`, ``realism=``) the robot has sensors: the disk
hardware layer's kernels on the disk's 8 states plus the swing, gimbal and flywheel
encoders (:func:`observe_full_hw`); the law and the on-board loops see the estimates
(:data:`SENSED`: the loops run unchanged on the estimate registers ``s[S_EST0:]``); eq.
(29) friction acts at the drive joint and at the contact about the vertical
(:func:`deriv_full_hw`). docs/full-robot.md, section Realism.
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import overload
from pydantic import BaseModel, ConfigDict, Field

from .._jit import kernel, where
from ..elementary import exp_k, tanh_k
from ..hardware import kernels as HK
from ..hardware import layout as HL
from ..hardware.settings import Realism
from ..hardware.settings import hp_vector as hardware_hp_vector
from ..model import (
    SAD,
    SB,
    SBD,
    SG,
    SGD,
    UA,
    UG,
    accelerations_s_k,
    lean_acceleration_sc_k,
    reduced_coefficients_s_k,
    sincos_k,
)
from ..robot import Robot
from .model import (
    N_MECH,
    S_BA,
    S_BAD,
    S_GA,
    S_GAD,
    S_TH,
    S_THD,
    contact_k,
    mech_deriv_k,
    mech_deriv_locked_k,
)
from .names import FP_C_YAW, PARAM_SYMBOLS
from .params import FullParams

__all__ = ["HP_NAMES", "STATE_NAMES", "LQR_STATES", "build_full_robot", "hp_vector",
           "S_TAU_D", "S_TAU_T", "N_STATE", "ONBOARD"]

S_TAU_D, S_TAU_T = N_MECH, N_MECH + 1
#: references of the tracking loop for torque-kind laws: integrated alpha_ddot, gamma_ddot
S_AREF, S_GREF = N_MECH + 2, N_MECH + 3
#: the reference disk of the model-following loop (:func:`onboard_model`): its lean, lean
#: rate, yaw rate and wheel rate
S_BM, S_BMD, S_ADM, S_GDM = N_MECH + 4, N_MECH + 5, N_MECH + 6, N_MECH + 7
#: The states the on-board loops read, in the order of the estimate registers: with
#: realism (:func:`build_full_robot`) the on-board computer's estimates of them are held
#: in s[S_EST0 + j] from each sample's ``observe`` to its ``on_sample``.
EST_STATES: tuple[str, ...] = (
    "beta", "gamma", "alpha_dot", "beta_dot", "gamma_dot", "theta", "beta_a", "theta_dot",
    "beta_a_dot", "gamma_a_dot",
)
_EST_IDX = (SB, SG, SAD, SBD, SGD, S_TH, S_BA, S_THD, S_BAD, S_GAD)
N_EST = len(EST_STATES)
S_EST0 = N_MECH + 8
N_STATE = S_EST0 + N_EST
STATE_NAMES: tuple[str, ...] = (
    "x", "y", "alpha", "beta", "gamma", "alpha_dot", "beta_dot", "gamma_dot",
    "theta", "beta_a", "gamma_a", "theta_dot", "beta_a_dot", "gamma_a_dot", "tau_d", "tau_t",
    "alpha_dot_ref", "gamma_dot_ref", "beta_model", "beta_dot_model", "alpha_dot_model",
    "gamma_dot_model", *(f"{n}_est" for n in EST_STATES),
)
#: States of the tracking loop (deviations from the steady turn at the commanded rates).
TRACK_STATES: tuple[str, ...] = (
    "beta", "theta", "beta_a", "alpha_dot", "beta_dot", "gamma_dot", "theta_dot", "beta_a_dot",
)
_TRACK_IDX = (SB, S_TH, S_BA, SAD, SBD, SGD, S_THD, S_BAD)
N_TRACK = len(TRACK_STATES)
#: wheel-rate grid of the gain schedule [rad/s]
SCHED_LO, SCHED_STEP, SCHED_N = -20.0, 2.0, 21
#: per grid point: K (2 x N_TRACK), then the steady-turn sensitivities per unit yaw rate
#: of (beta, theta, beta_a, tau_d, tau_t)
SCHED_STRIDE = 2 * N_TRACK + 5
#: States of the standstill LQR, in the order of the columns of K (deviations from
#: beta = pi/2, gamma = gamma_ref, theta = 0, beta_a = beta_a_ref, zero rates).
LQR_STATES: tuple[str, ...] = (
    "beta", "gamma", "theta", "beta_a", "alpha_dot", "beta_dot", "gamma_dot", "theta_dot",
    "beta_a_dot",
)
_LQR_IDX = (SB, SG, S_TH, S_BA, SAD, SBD, SGD, S_THD, S_BAD)

HP_NAMES: tuple[str, ...] = (
    *PARAM_SYMBOLS,
    "flywheel_rate", "spin_gain", "spin_on", "spin_torque_max", "drive_torque_max",
    "tilt_torque_max", "tilt_rate_max", "tilt_max", "mu", "k_tilt", "k_center", "k_yaw",
    "k_wheel", "h_comp", "J_disk", "M11_disk", "gamma_ref", "beta_a_ref", "tilt_servo",
    *(f"K_{i}_{j}" for i in ("d", "t") for j in range(len(LQR_STATES))),
    "yaw_rate_max", "yaw_accel_max", "wheel_accel_max", "period",
    "disk_m", "disk_R", "disk_Ix", "disk_Iz", "disk_g", "model_view",
    # model-following loop (fullrobust): share of the wheel-rate reference's cut that
    # keeps the commanded path curvature when the yaw reference is limited
    "curvature_hold",
    # and the share of the tilt motor's torque a steady yaw may take (h alpha_dot)
    "yaw_tilt_share",
    *(f"sched_{k}_{j}" for k in range(SCHED_N) for j in range(SCHED_STRIDE)),
    # realism: the disk's hardware vector (gyrover.hardware.layout.HP_NAMES), then the
    # full robot's own encoders [counts per revolution]
    *(f"hw_{n}" for n in HL.HP_NAMES),
    "enc_swing_cpr", "enc_gimbal_cpr", "enc_fly_cpr",
    # gains of the joint trackers (theta, beta_a): 3 w, 3 w^2, w^3
    "joint_l1", "joint_l2", "joint_l3",
)
_I = {n: i for i, n in enumerate(HP_NAMES)}
H_RATE, H_SPIN_GAIN, H_SPIN_ON, H_SPIN_MAX = (_I["flywheel_rate"], _I["spin_gain"],
                                              _I["spin_on"], _I["spin_torque_max"])
H_DRIVE_MAX, H_TILT_TMAX, H_TILT_RMAX, H_TILT_MAX = (
    _I["drive_torque_max"], _I["tilt_torque_max"], _I["tilt_rate_max"], _I["tilt_max"])
H_MU, H_KT, H_KC, H_KYAW, H_KWHEEL = _I["mu"], _I["k_tilt"], _I["k_center"], _I["k_yaw"], \
    _I["k_wheel"]
H_HCOMP, H_JDISK, H_M11, H_GREF, H_BAREF = (_I["h_comp"], _I["J_disk"], _I["M11_disk"],
                                            _I["gamma_ref"], _I["beta_a_ref"])
H_KD0, H_KT0 = _I["K_d_0"], _I["K_t_0"]
H_SERVO = _I["tilt_servo"]
H_PERIOD, H_DISK = _I["period"], _I["disk_m"]
H_YMAX, H_YACC, H_WACC = _I["yaw_rate_max"], _I["yaw_accel_max"], _I["wheel_accel_max"]
H_SCHED = _I["sched_0_0"]
H_MODEL = _I["model_view"]
H_CURV, H_YSHARE = _I["curvature_hold"], _I["yaw_tilt_share"]
H_IZF = PARAM_SYMBOLS.index("Iz_f")
H_HW, N_HW = _I["hw_est"], HL.N_HP
H_SWING_CPR, H_GIMBAL_CPR, H_FLY_CPR = (_I["enc_swing_cpr"], _I["enc_gimbal_cpr"],
                                        _I["enc_fly_cpr"])
H_JL1 = _I["joint_l1"]
#: estimator memory: the disk's (gyrover.hardware.layout), then the trackers of theta
#: and beta_a (angle, rate, acceleration each), the flywheel encoder's last count and rate
E_TH0 = HL.N_EM
E_BA0 = HL.N_EM + 3
E_FLY_COUNT, E_FLY_RATE = HL.N_EM + 6, HL.N_EM + 7
N_EM = HL.N_EM + 8
N_LQR = len(LQR_STATES)
N_HP = len(HP_NAMES)
_HALF_PI = 0.5 * math.pi


@kernel
def _clip(x, m):
    return np.minimum(np.maximum(x, -m), m)


@kernel
def spin_torque_k(hp, s):
    """Flywheel speed servo: ``clip(spin_gain (flywheel_rate - gamma_a_dot))`` [N m]."""
    return hp[H_SPIN_ON] * _clip(hp[H_SPIN_GAIN] * (hp[H_RATE] - s[S_GAD]), hp[H_SPIN_MAX])


@kernel
def tilt_torque_k(hp, s):
    """Tilt motor torque: the held torque s[S_TAU_T], or with ``tilt_servo = 1`` the
    analogue rate servo ``clip(k_tilt (s[S_TAU_T] - beta_a_dot))`` tracking the held
    tilt-rate command s[S_TAU_T] [N m]."""
    servo = _clip(hp[H_KT] * (s[S_TAU_T] - s[S_BAD]), hp[H_TILT_TMAX])
    return hp[H_SERVO] * servo + (1.0 - hp[H_SERVO]) * s[S_TAU_T]


@kernel
def _held(s, ds):
    """The held commands, references and the reference disk change only at samples."""
    for j in range(S_TAU_D, N_STATE):
        ds[j] = 0.0 * s[j]


@kernel
def deriv_full(pp, hp, s, u, ds):
    """Plant under the held drive torque, the tilt motor and the spin servo (pp unused:
    the plant's parameters are hp[:14])."""
    mech_deriv_k(hp, s, s[S_TAU_D], tilt_torque_k(hp, s), spin_torque_k(hp, s), ds)
    ds[S_TAU_D] = 0.0 * s[S_TAU_D]
    ds[S_TAU_T] = 0.0 * s[S_TAU_T]
    _held(s, ds)


@kernel
def deriv_full_locked(pp, hp, s, u, ds):
    """:func:`deriv_full` with the tilt joint rigid (beta_a held, no tilt torque)."""
    mech_deriv_locked_k(hp, s, s[S_TAU_D], 0.0 * s[S_TAU_T], spin_torque_k(hp, s), ds)
    ds[S_TAU_D] = 0.0 * s[S_TAU_D]
    ds[S_TAU_T] = 0.0 * s[S_TAU_T]
    _held(s, ds)


@kernel
def observe_full(t, k, s, hp, seed, em, sh):
    """Exact disk states; with h_comp = 1, gamma_dot + h / (Iz + m R^2) for gamma_dot.

    With ``model_view = 1`` (the model-following loop, :func:`onboard_model`) the lean,
    lean rate, yaw rate and wheel rate are the reference disk's; the position, heading
    and rolling angle stay the robot's."""
    for j in range(8):
        sh[j] = s[j]
    v = hp[H_MODEL]
    sh[SB] = s[SB] + v * (s[S_BM] - s[SB])
    sh[SBD] = s[SBD] + v * (s[S_BMD] - s[SBD])
    sh[SAD] = s[SAD] + v * (s[S_ADM] - s[SAD])
    sh[SGD] = s[SGD] + v * (s[S_GDM] - s[SGD])
    h = hp[H_IZF] * hp[H_RATE]
    sh[SGD] = sh[SGD] + hp[H_HCOMP] * h / hp[H_JDISK]


@kernel
def _hold(s, tau_d, tau_t, hp):
    """Hold the drive torque and the tilt command (a torque, or with tilt_servo = 1 a
    tilt rate) until the next sample, clipped to the motor limits."""
    s[S_TAU_D] = _clip(tau_d, hp[H_DRIVE_MAX])
    lim = hp[H_SERVO] * 0.9 * hp[H_TILT_RMAX] + (1.0 - hp[H_SERVO]) * hp[H_TILT_TMAX]
    s[S_TAU_T] = _clip(tau_t, lim)


@kernel
def onboard_none(t, s, u, hp):
    """No tilt and no drive torque."""
    _hold(s, 0.0 * s[SB], 0.0 * s[SB], hp)


@kernel
def _lqr_torques(s, hp, scale):
    """``(tau_d, tau_t) = -K dx`` on :data:`LQR_STATES`, the tilt row's terms times
    ``scale`` (1.0: the LQR itself, exactly)."""
    td = 0.0 * s[SB]
    tt = 0.0 * s[SB]
    for j in range(N_LQR):
        x = s[_LQR_IDX[j]]
        if j == 0:
            x = x - _HALF_PI
        elif j == 1:
            x = x - hp[H_GREF]
        elif j == 3:
            x = x - hp[H_BAREF]
        td = td - hp[H_KD0 + j] * x
        tt = tt - hp[H_KT0 + j] * x * scale
    return td, tt


@kernel
def onboard_lqr(t, s, u, hp):
    """Standstill LQR: ``(tau_d, tau_t) = -K dx`` on :data:`LQR_STATES`."""
    td, tt = _lqr_torques(s, hp, 1.0)
    _hold(s, td, tt, hp)


@kernel
def onboard_nonlinear(t, s, u, hp):
    """Standstill balance, nonlinear: the LQR law with its lean and tilt terms passed
    through ``tanh`` scaled to the tilt torque limit, so that a large lean asks for the
    largest torque rather than an impossible one, and with the gyroscopic gain scaled by
    the flywheel's actual momentum (``h / h_nominal``)."""
    h_ratio = s[S_GAD] / hp[H_RATE]
    td, tt = _lqr_torques(s, hp, where_pos(h_ratio))
    m = hp[H_TILT_TMAX]
    _hold(s, td, m * tanh_k(tt / m), hp)


@kernel
def where_pos(x):
    """max(x, 0.1): the momentum ratio, kept away from zero."""
    return np.maximum(x, 0.1)


@kernel
def _realise_u1(s, u1, hp):
    """Tilt-rate command realising a torque u1 about the vertical by the tilt's
    gyroscopic reaction ``-h beta_a_dot cos(beta_a)``: ``-u1 / (h cos beta_a) - k_center
    beta_a`` (the servo clips it to 0.9 tilt_rate_max)."""
    h = hp[H_IZF] * hp[H_RATE]
    sba, cba = sincos_k(s[S_BA])
    return -u1 / (h * np.maximum(cba, 0.2)) - hp[H_KC] * s[S_BA]


@kernel
def onboard_torque(t, s, u, hp):
    """Realise the disk model's torques: u1 by the tilt loop, u2 by the drive motor."""
    _hold(s, u[UG], _realise_u1(s, u[UA], hp), hp)


@kernel
def onboard_velocity(t, s, u, hp):
    """Realise eq. (18)'s rate commands (alpha_dot*, gamma_dot*) by rate loops."""
    u1 = hp[H_KYAW] * (u[UA] - s[SAD])
    u2 = hp[H_KWHEEL] * (u[UG] - s[SGD])
    _hold(s, u2, _realise_u1(s, u1, hp), hp)


@kernel
def _track(s, ad_ref, gd_ref, hp):
    """Balance-and-steer loop: ``u = u_ref - K(Omega) (x - x_ref)`` with K and the
    steady-turn reference interpolated on the wheel-rate grid at Omega = gamma_dot."""
    f = (s[SGD] - SCHED_LO) / SCHED_STEP
    f = np.minimum(np.maximum(f, 0.0), SCHED_N - 1.000001)
    k0 = np.floor(f)
    w = f - k0
    td = 0.0 * s[SB]
    tt = 0.0 * s[SB]
    for j in range(N_TRACK):
        # reference of state j (per unit yaw rate for beta, theta, beta_a)
        ref = 0.0 * s[SB]
        if j < 3:
            ref = _sched(hp, k0, w, 2 * N_TRACK + j) * ad_ref
        elif j == 3:
            ref = ad_ref
        elif j == 5:
            ref = gd_ref
        x = s[_TRACK_IDX[j]] - ref
        if j == 0:
            x = x - _HALF_PI
        td = td - _sched(hp, k0, w, j) * x
        tt = tt - _sched(hp, k0, w, N_TRACK + j) * x
    td = td + _sched(hp, k0, w, 2 * N_TRACK + 3) * ad_ref
    tt = tt + _sched(hp, k0, w, 2 * N_TRACK + 4) * ad_ref
    _hold(s, td, tt, hp)


@kernel
def _sched(hp, k0, w, j):
    """Entry j of the schedule, interpolated linearly between grid points k0, k0 + 1."""
    i0 = H_SCHED + k0 * SCHED_STRIDE + j
    return _take(hp, i0) * (1.0 - w) + _take(hp, i0 + SCHED_STRIDE) * w


def _take(hp, i):
    """``hp[i]`` for an index i held as a float: per run in numpy (hp (n_hp, N), i (N,)
    or scalar), a scalar load under numba (see the overload below)."""
    i = np.asarray(i).astype(np.int64)
    if hp.ndim == 1:
        return hp[i]
    return hp[np.broadcast_to(i, hp.shape[1:]), np.arange(hp.shape[1])]


@overload(_take)
def _take_nb(hp, i):
    def impl(hp, i):
        return hp[int(i)]

    return impl


@kernel
def _slew(s, ad_cmd, gd_cmd, hp):
    """Move the held references towards the commands at the slew limits; yaw rate
    reference within +-yaw_rate_max."""
    dt = hp[H_PERIOD]
    a = s[S_AREF] + _clip(ad_cmd - s[S_AREF], hp[H_YACC] * dt)
    s[S_AREF] = _clip(a, hp[H_YMAX])
    s[S_GREF] = s[S_GREF] + _clip(gd_cmd - s[S_GREF], hp[H_WACC] * dt)


#: yaw rate [rad/s] below which :func:`_path_scale` does not cut the wheel rate (the
#: ratio of two small yaw rates says nothing about the path)
PATH_SCALE_EPS = 0.05


@kernel
def _path_scale(ad_cmd, a_ref, hp):
    """Factor on the wheel-rate command that keeps the path curvature ``alpha_dot /
    (R gamma_dot)`` of the commands when the yaw reference ``a_ref`` falls short of the
    command ``ad_cmd`` (rate limit or slew): ``1 - c (1 - min(1, (|a_ref| + eps) /
    (|ad_cmd| + eps)))``, c = ``curvature_hold`` (0: no cut, exactly 1)."""
    r = (np.abs(a_ref) + PATH_SCALE_EPS) / (np.abs(ad_cmd) + PATH_SCALE_EPS)
    return 1.0 - hp[H_CURV] * (1.0 - np.minimum(r, 1.0))


@kernel
def yaw_limit_k(hp):
    """Largest yaw-rate reference of the model loop: ``min(yaw_rate_max, yaw_tilt_share
    tilt_torque_max / |h|)``. A steady yaw alpha_dot costs the tilt motor ``h alpha_dot``
    (the gimbal held against the gyroscopic torque; the schedule's steady-turn tilt
    torque per yaw rate is -h at every wheel rate): the share left is the LQR's for its
    transients."""
    h = np.abs(hp[H_IZF] * hp[H_RATE])
    return np.minimum(hp[H_YMAX], hp[H_YSHARE] * hp[H_TILT_TMAX] / np.maximum(h, 1e-12))


@kernel
def _slew_path(s, ad_cmd, gd_cmd, hp):
    """:func:`_slew` within :func:`yaw_limit_k`, with the wheel-rate command cut by
    :func:`_path_scale`: where the robot cannot yaw as fast as the law asks it rolls
    slower, so that its contact path keeps the curvature the law commanded (eq. 17: the
    path depends on the heading and the distance rolled, not on the time)."""
    dt = hp[H_PERIOD]
    a = s[S_AREF] + _clip(ad_cmd - s[S_AREF], hp[H_YACC] * dt)
    a = _clip(a, yaw_limit_k(hp))
    s[S_AREF] = a
    gd = gd_cmd * _path_scale(ad_cmd, a, hp)
    s[S_GREF] = s[S_GREF] + _clip(gd - s[S_GREF], hp[H_WACC] * dt)


@kernel
def onboard_track(t, s, u, hp):
    """Realise eq. (18)'s rate commands (alpha_dot*, gamma_dot*) = u by the gain-scheduled
    balance-and-steer loop (:func:`_track`), through slew-limited references."""
    _slew(s, u[UA], u[UG], hp)
    _track(s, s[S_AREF], s[S_GREF], hp)


@kernel
def onboard_track_torque(t, s, u, hp):
    """Realise eq. (1)'s torques (u1, u2): the disk model's accelerations (alpha_ddot,
    gamma_ddot) under them, integrated into rate references, tracked by :func:`_track`."""
    sb, cb = sincos_k(s[SB])
    aa, bb, gg = accelerations_s_k(hp[H_DISK], hp[H_DISK + 1], hp[H_DISK + 2],
                                   hp[H_DISK + 3], hp[H_DISK + 4], sb, cb, s[SAD], s[SBD],
                                   s[SGD] - 0.0, u[UA], u[UG])
    dt = hp[H_PERIOD]
    _slew(s, s[S_AREF] + aa * dt, s[S_GREF] + gg * dt, hp)
    _track(s, s[S_AREF], s[S_GREF], hp)


@kernel
def _disk_lean_rk4(hp, b, bd, ad, gd, dt):
    """One RK4 step of length dt of the velocity-command disk's lean (eq. 18, corrected):
    ``beta'' = -G_m cos b - I_m cos b sin b ad^2 - J_m sin b ad gd`` at held rates."""
    Gm, Im, Jm = reduced_coefficients_s_k(hp[H_DISK], hp[H_DISK + 1], hp[H_DISK + 2],
                                          hp[H_DISK + 3], hp[H_DISK + 4])
    s1, c1 = sincos_k(b)
    a1 = lean_acceleration_sc_k(Gm, Im, Jm, s1, c1, ad, gd)
    s2, c2 = sincos_k(b + 0.5 * dt * bd)
    a2 = lean_acceleration_sc_k(Gm, Im, Jm, s2, c2, ad, gd)
    s3, c3 = sincos_k(b + 0.5 * dt * (bd + 0.5 * dt * a1))
    a3 = lean_acceleration_sc_k(Gm, Im, Jm, s3, c3, ad, gd)
    s4, c4 = sincos_k(b + dt * (bd + 0.5 * dt * a2))
    a4 = lean_acceleration_sc_k(Gm, Im, Jm, s4, c4, ad, gd)
    b_new = b + dt * bd + dt * dt / 6.0 * (a1 + a2 + a3)
    bd_new = bd + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return b_new, bd_new


@kernel
def _disk_acc(hp, b, ad, bd, gd, u1, u2):
    sb, cb = sincos_k(b)
    return accelerations_s_k(hp[H_DISK], hp[H_DISK + 1], hp[H_DISK + 2], hp[H_DISK + 3],
                             hp[H_DISK + 4], sb, cb, ad, bd, gd, u1, u2)


@kernel
def _disk_rk4(hp, b, ad, bd, gd, u1, u2, dt):
    """One RK4 step of the torque-driven disk (eq. 1) in (beta, alpha_dot, beta_dot,
    gamma_dot) under held torques (u1, u2); alpha, gamma and the contact point are not
    needed (eq. 1 does not depend on them)."""
    h2 = 0.5 * dt
    a1, b1, g1 = _disk_acc(hp, b, ad, bd, gd, u1, u2)
    a2, b2, g2 = _disk_acc(hp, b + h2 * bd, ad + h2 * a1, bd + h2 * b1, gd + h2 * g1, u1, u2)
    bd2 = bd + h2 * b1
    a3, b3, g3 = _disk_acc(hp, b + h2 * bd2, ad + h2 * a2, bd + h2 * b2, gd + h2 * g2, u1, u2)
    bd3 = bd + h2 * b2
    a4, b4, g4 = _disk_acc(hp, b + dt * bd3, ad + dt * a3, bd + dt * b3, gd + dt * g3, u1, u2)
    bd4 = bd + dt * b3
    w = dt / 6.0
    return (b + w * (bd + 2.0 * bd2 + 2.0 * bd3 + bd4),
            ad + w * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
            bd + w * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
            gd + w * (g1 + 2.0 * g2 + 2.0 * g3 + g4))


@kernel
def onboard_model(t, s, u, hp):
    """Model following for eq. (18)'s rate commands (alpha_dot*, gamma_dot*) = u.

    The law closes its lean loop on a reference disk (the velocity-command model of
    eq. 18, advanced one sample under u, exactly as the disk it was designed for), and
    the robot realises that disk's rates with the balance-and-steer loop
    (:func:`_track`): the lean the robot needs for those rates is the flywheel robot's
    own (held by the loop), not the disk's, so the law never answers it."""
    b, bd = _disk_lean_rk4(hp, s[S_BM], s[S_BMD], u[UA], u[UG], hp[H_PERIOD])
    s[S_BM] = b
    s[S_BMD] = bd
    s[S_ADM] = u[UA] + 0.0 * b
    s[S_GDM] = u[UG] + 0.0 * b
    _slew_path(s, s[S_ADM], s[S_GDM], hp)
    _track(s, s[S_AREF], s[S_GREF], hp)


@kernel
def onboard_model_torque(t, s, u, hp):
    """Model following for eq. (1)'s torques (u1, u2) = u: a reference disk (eq. 1,
    advanced one sample under u) whose lean and rates the law sees; the robot realises
    the disk's yaw and wheel rates with :func:`_track`."""
    b, ad, bd, gd = _disk_rk4(hp, s[S_BM], s[S_ADM], s[S_BMD], s[S_GDM], u[UA], u[UG],
                              hp[H_PERIOD])
    s[S_BM] = b
    s[S_ADM] = ad
    s[S_BMD] = bd
    s[S_GDM] = gd
    _slew(s, ad, gd, hp)
    _track(s, s[S_AREF], s[S_GREF], hp)


ONBOARD = {"none": onboard_none, "lqr": onboard_lqr, "nonlinear": onboard_nonlinear,
           "torque": onboard_torque, "velocity": onboard_velocity, "track": onboard_track,
           "track-torque": onboard_track_torque, "model": onboard_model,
           "model-torque": onboard_model_torque}


def hp_vector(fp: FullParams, *, spin_on: bool = True, h_comp: bool = False,
              K: np.ndarray | None = None, gamma_ref: float = 0.0,
              tilt_servo: bool = False, period: float = 1e-3,
              schedule: np.ndarray | None = None, model_view: bool = False,
              realism: Realism | None = None, sensors: FullSensors | None = None
              ) -> np.ndarray:
    """The hardware vector of :data:`HP_NAMES` for the robot ``fp``.

    ``realism`` fills the ``hw_*`` slots (the disk's hardware vector,
    :func:`gyrover.hardware.settings.hp_vector` with ``fp.disk_params()`` as the nominal
    model; default the ideal preset) and ``sensors`` the full robot's own encoders; both
    are read only by the kernels :func:`build_full_robot` picks when given a realism.
    """
    hp = np.zeros(N_HP)
    hp[:len(PARAM_SYMBOLS)] = fp.vector()
    dp = fp.disk_params()
    vals = {
        "flywheel_rate": fp.flywheel_rate, "spin_gain": fp.spin_gain,
        "spin_on": 1.0 if spin_on else 0.0, "spin_torque_max": fp.spin_torque_max,
        "drive_torque_max": fp.drive_torque_max, "tilt_torque_max": fp.tilt_torque_max,
        "tilt_rate_max": fp.tilt_rate_max, "tilt_max": fp.tilt_max, "mu": fp.mu,
        "k_tilt": fp.k_tilt, "k_center": fp.k_center, "k_yaw": fp.k_yaw,
        "k_wheel": fp.k_wheel, "h_comp": 1.0 if h_comp else 0.0,
        "J_disk": dp.Iz + dp.m * dp.R**2, "M11_disk": dp.Ix, "gamma_ref": gamma_ref,
        "beta_a_ref": fp.beta_a0, "tilt_servo": 1.0 if tilt_servo else 0.0,
        "yaw_rate_max": fp.yaw_rate_max, "yaw_accel_max": fp.yaw_accel_max,
        "wheel_accel_max": fp.wheel_accel_max, "period": period,
        "disk_m": dp.m, "disk_R": dp.R, "disk_Ix": dp.Ix, "disk_Iz": dp.Iz, "disk_g": dp.g,
        "model_view": 1.0 if model_view else 0.0, "curvature_hold": fp.curvature_hold,
        "yaw_tilt_share": fp.yaw_tilt_share,
    }
    for k, v in vals.items():
        hp[_I[k]] = v
    if K is not None:
        K = np.asarray(K, dtype=float)
        if K.shape != (2, N_LQR):
            raise ValueError(f"K must have shape (2, {N_LQR}), got {K.shape}")
        hp[H_KD0:H_KD0 + N_LQR] = K[0]
        hp[H_KT0:H_KT0 + N_LQR] = K[1]
    if schedule is not None:
        schedule = np.asarray(schedule, dtype=float)
        if schedule.shape != (SCHED_N, SCHED_STRIDE):
            raise ValueError(f"schedule must have shape ({SCHED_N}, {SCHED_STRIDE})")
        hp[H_SCHED:H_SCHED + SCHED_N * SCHED_STRIDE] = schedule.ravel()
    r = realism if realism is not None else Realism()
    check_full_realism(r)
    fs = sensors if sensors is not None else FullSensors()
    hp[H_HW:H_HW + N_HW] = hardware_hp_vector(r, fp.disk_params())
    hp[H_SWING_CPR] = fs.enc_swing_cpr
    hp[H_GIMBAL_CPR] = fs.enc_gimbal_cpr
    hp[H_FLY_CPR] = r.enc_fly_cpr
    w = fs.est_joint_bandwidth
    hp[H_JL1:H_JL1 + 3] = 3.0 * w, 3.0 * w * w, w**3
    return hp


def build_full_robot(fp: FullParams, onboard: str, *, kind: str = "torque",
                     h_comp: bool = False, K: np.ndarray | None = None,
                     gamma_ref: float = 0.0, period: float = 1e-3,
                     schedule: np.ndarray | None = None, realism: Realism | None = None,
                     sensors: FullSensors | None = None) -> Robot:
    """The full robot as a :class:`gyrover.sim.Robot` (n_state :data:`N_STATE`).

    ``onboard``: a key of :data:`ONBOARD`; ``kind``: the commands the outer controller
    gives (``torque``: eq. 1, ``velocity``: eq. 18). ``realism`` (None: exact states, no
    joint friction, the kernels of the ideal robot) gives the robot the disk's sensors,
    estimator and eq. (29) friction (:func:`observe_full_hw`, :func:`deriv_full_hw`) and
    its own encoders (``sensors``); the on-board loops then run on the estimates too
    (:data:`SENSED`). Raises ``ValueError`` for realism pieces the full robot does not
    have (:data:`NOT_FOR_FULL`).
    """
    if onboard not in ONBOARD:
        raise ValueError(f"unknown on-board loop {onboard!r} (choose from {', '.join(ONBOARD)})")
    if onboard in ("lqr", "nonlinear") and K is None:
        raise ValueError(f"on-board loop {onboard!r} needs the gain K")
    if onboard in ("track", "track-torque", "model", "model-torque") and schedule is None:
        raise ValueError(f"on-board loop {onboard!r} needs the gain schedule")
    hp = hp_vector(fp, spin_on=onboard != "none", h_comp=h_comp, K=K, gamma_ref=gamma_ref,
                   tilt_servo=onboard in ("torque", "velocity"), period=period,
                   schedule=schedule, model_view=onboard in ("model", "model-torque"),
                   realism=realism, sensors=sensors)
    if realism is None:
        deriv = deriv_full_locked if fp.tilt_locked else deriv_full
        outputs = outputs_full_locked if fp.tilt_locked else outputs_full
        return Robot(f"full/{onboard}", kind, deriv, on_sample=ONBOARD[onboard],
                     observe=observe_full, hp=hp, n_state=N_STATE, continuous_ok=False,
                     output_names=OUTPUT_NAMES, outputs=outputs, end_reasons=END_REASONS,
                     check=check_full)
    deriv = deriv_full_locked_hw if fp.tilt_locked else deriv_full_hw
    outputs = outputs_full_locked_hw if fp.tilt_locked else outputs_full_hw
    return Robot(f"full/{onboard}/{realism.label()}", kind, deriv, on_sample=SENSED[onboard],
                 observe=observe_full_hw, hp=hp, n_state=N_STATE, n_em=N_EM,
                 continuous_ok=False, output_names=OUTPUT_NAMES, outputs=outputs,
                 end_reasons=END_REASONS, check=check_full)


def initial_state(fp: FullParams, s8: np.ndarray) -> np.ndarray:
    """Full state from the disk's 8 (flywheel at its rate, tilt beta_a0, rest at 0)."""
    s8 = np.asarray(s8, dtype=float)
    s = np.zeros(s8.shape[:-1] + (N_STATE,))
    s[..., :8] = s8
    s[..., S_BA] = fp.beta_a0
    s[..., S_GAD] = fp.flywheel_rate
    s[..., S_AREF] = s8[..., SAD]
    s[..., S_GREF] = s8[..., SGD]
    s[..., S_BM] = s8[..., SB]
    s[..., S_BMD] = s8[..., SBD]
    s[..., S_ADM] = s8[..., SAD]
    s[..., S_GDM] = s8[..., SGD]
    return s


__all__ += ["initial_state", "spin_torque_k", "tilt_torque_k", "deriv_full", "deriv_full_locked",
            "observe_full"]


# ---------------------------------------------------------------- what the engine records
#: Signals the engine records for the full robot (trajectory columns after the disk's
#: ``t``, 8 states, ``u1``, ``u2``): the mechanism's and flywheel's states, the contact
#: normal force ``N`` [N], the friction use ``|F_t| / N`` and the three motor torques.
OUTPUT_NAMES: tuple[str, ...] = (
    "theta", "beta_a", "gamma_a", "theta_dot", "beta_a_dot", "gamma_a_dot",
    "normal_force", "friction_use", "tau_d", "tau_t", "tau_s",
)
_OUT_STATES = (S_TH, S_BA, S_GA, S_THD, S_BAD, S_GAD)  # the first six outputs
O_NORMAL, O_USE, O_TAU_D, O_TAU_T, O_TAU_S = range(6, 11)
#: How a run of the full robot ends besides the engine's own reasons.
END_REASONS: tuple[str, ...] = ("lift-off", "slip", "tilt range", "tilt rate")
E_LIFT_OFF, E_SLIP, E_TILT_RANGE, E_TILT_RATE = range(1, 5)


@kernel
def _signals(hp, s, ds, out):
    """:data:`OUTPUT_NAMES` from the state and its rates ``ds``."""
    for j in range(6):
        out[j] = s[_OUT_STATES[j]]
    fx, fy, fz = contact_k(hp, s, ds)
    out[O_NORMAL] = fz
    out[O_USE] = where(fz > 0.0, np.sqrt(fx * fx + fy * fy) / fz, np.inf)
    out[O_TAU_D] = s[S_TAU_D]
    out[O_TAU_T] = tilt_torque_k(hp, s)
    out[O_TAU_S] = spin_torque_k(hp, s)


@kernel
def outputs_full(pp, hp, s, u, ds, out):
    """The robot's recorded signals (:data:`OUTPUT_NAMES`) under the held torques."""
    deriv_full(pp, hp, s, u, ds)
    _signals(hp, s, ds, out)


@kernel
def outputs_full_locked(pp, hp, s, u, ds, out):
    """:func:`outputs_full` with the tilt joint rigid."""
    deriv_full_locked(pp, hp, s, u, ds)
    _signals(hp, s, ds, out)


@kernel
def check_full(t, s, u, hp, out):
    """End of a run at a control sample (after the on-board loop's hold): lift-off
    (``N <= 0``), slip (``|F_t| / N > mu``), tilt out of ``+-tilt_max``, tilt rate out of
    ``+-tilt_rate_max``; 0 while none holds (codes: 1-based in :data:`END_REASONS`)."""
    return where(out[O_NORMAL] <= 0.0, E_LIFT_OFF,
                 where(out[O_USE] > hp[H_MU], E_SLIP,
                       where(np.abs(s[S_BA]) > hp[H_TILT_MAX], E_TILT_RANGE,
                             where(np.abs(s[S_BAD]) > hp[H_TILT_RMAX], E_TILT_RATE, 0))))


__all__ += ["OUTPUT_NAMES", "END_REASONS", "outputs_full", "outputs_full_locked", "check_full"]


# ------------------------------------------------------------------------------ realism
#: Realism keys of the disk's hardware layer that the full robot has no counterpart for:
#: the disk's abstract u1/u2 actuators (the full robot's motors are its own, with the
#: limits of :class:`FullParams`), the lean friction (beta is not a joint), the disk's
#: push (an impulse mapped through the disk's mass matrix), the slope (gravity on a plane
#: is not in the full derivation) and the disk's stand-in flywheel spin.
NOT_FOR_FULL: tuple[str, ...] = (
    "actuators", "act_steer_torque_max", "act_drive_torque_max", "act_torque_lag",
    "act_steer_bandwidth", "act_drive_bandwidth", "act_steer_rate_max", "act_drive_rate_max",
    "friction_lean", "push", "push_time", "push_dbeta_dot", "push_dalpha_dot", "slope",
    "slope_dir", "enc_fly_spin",
)


class FullSensors(BaseModel):
    """The full robot's sensors that the disk does not have (docs/full-robot.md).

    The paper publishes no sensor figures; these are the size of a common catalogue
    quadrature encoder (1024 lines, 4096 counts per revolution) on the joint's shaft.
    The flywheel encoder is the disk layer's ``enc_fly_cpr`` (1000 counts per rev).
    They act with the realism switch ``enc`` (off: exact angles), and their rates are
    estimated with the wheel encoder's tracker (``est_enc_bandwidth``).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")
    enc_swing_cpr: int = Field(4096, gt=0, description="pendulum swing (theta) encoder counts "
                               "per revolution")
    enc_gimbal_cpr: int = Field(4096, gt=0, description="flywheel tilt (beta_a) encoder counts "
                                "per revolution")
    est_joint_bandwidth: float = Field(300.0, gt=0, le=400.0, allow_inf_nan=False,
                                       description="bandwidth of the theta and beta_a rate "
                                       "trackers [rad/s]")


def check_full_realism(r: Realism) -> None:
    """Raise ``ValueError`` when ``r`` switches on a piece the full robot does not have."""
    if r.push or r.friction_lean or r.slope != 0.0:
        what = "push" if r.push else "friction_lean" if r.friction_lean else "slope"
        raise ValueError(f"{what}: not available for the full robot")


@kernel
def observe_full_hw(t, k, s, hp, seed, em, sh):
    """Sensors and estimator of the full robot at control sample ``k``.

    The disk's kernel (:func:`gyrover.hardware.kernels.observe` on the ``hw_*`` slots)
    estimates the disk's 8 states from the wheel encoder, the gyros, the tilt sensor
    and the camera; the swing (theta), gimbal (beta_a) and flywheel (gamma_a) encoders
    are read with :func:`gyrover.hardware.kernels.encoder_reading_k`, theta and beta_a
    tracked by :func:`gyrover.hardware.kernels.tracker3_k`, the flywheel rate taken as
    the count change over the sample period. After a gap (an update at least the joint
    trackers' stable step, :data:`gyrover.hardware.layout.TRACKER3_MAX_WDT` /
    est_joint_bandwidth: samples were missed), the trackers restart from the readings,
    their rates the mean over the gap, as the disk's estimator does, instead of being
    stepped over it. A scenario's control period is below that step
    (``est_joint_bandwidth`` is checked against it), so an offline run never takes this
    branch. The estimates of :data:`EST_STATES` go to the registers ``s[S_EST0 + j]``
    for the on-board loop; the law sees ``sh`` with the model-following and h_comp views
    of :func:`observe_full` applied to the estimate.
    """
    hw = hp[H_HW:H_HW + N_HW]
    first = k == 0
    dt = where(first, 0.0, t - em[HL.E_TPREV])
    HK.observe(t, k, s, hw, seed, em, sh)
    enc = hw[HL.H_ENC] > 0.5
    zth = where(enc, HK.encoder_reading_k(s[S_TH], hp[H_SWING_CPR]), s[S_TH])
    zba = where(enc, HK.encoder_reading_k(s[S_BA], hp[H_GIMBAL_CPR]), s[S_BA])
    zfa = HK.encoder_reading_k(s[S_GA], hp[H_FLY_CPR])
    l1, l2, l3 = hp[H_JL1], hp[H_JL1 + 1], hp[H_JL1 + 2]
    th, thd, thdd = HK.tracker3_k(zth, em[E_TH0], em[E_TH0 + 1], em[E_TH0 + 2], dt, l1, l2,
                                  l3, first, s[S_THD])
    ba, bad, badd = HK.tracker3_k(zba, em[E_BA0], em[E_BA0 + 1], em[E_BA0 + 2], dt, l1, l2,
                                  l3, first, s[S_BAD])
    gap = HK.tracker3_gap_k(k, dt, l1)
    th, thd, thdd = HK.tracker3_restart_k(gap, zth, em[E_TH0], dt, th, thd, thdd)
    ba, bad, badd = HK.tracker3_restart_k(gap, zba, em[E_BA0], dt, ba, bad, badd)
    dts = where(first, 1.0, dt)
    fly = where(first, s[S_GAD], (zfa - em[E_FLY_COUNT]) / dts)
    fly = where(enc, fly, s[S_GAD])
    em[E_TH0] = th
    em[E_TH0 + 1] = thd
    em[E_TH0 + 2] = thdd
    em[E_BA0] = ba
    em[E_BA0 + 1] = bad
    em[E_BA0 + 2] = badd
    em[E_FLY_COUNT] = zfa
    em[E_FLY_RATE] = fly
    on = hw[HL.H_EST] > 0.5
    s[S_EST0] = sh[SB]
    s[S_EST0 + 1] = sh[SG]
    s[S_EST0 + 2] = sh[SAD]
    s[S_EST0 + 3] = sh[SBD]
    s[S_EST0 + 4] = sh[SGD]
    s[S_EST0 + 5] = where(on, th, s[S_TH])
    s[S_EST0 + 6] = where(on, ba, s[S_BA])
    s[S_EST0 + 7] = where(on, thd, s[S_THD])
    s[S_EST0 + 8] = where(on, bad, s[S_BAD])
    s[S_EST0 + 9] = where(on, fly, s[S_GAD])
    v = hp[H_MODEL]
    sh[SB] = sh[SB] + v * (s[S_BM] - sh[SB])
    sh[SBD] = sh[SBD] + v * (s[S_BMD] - sh[SBD])
    sh[SAD] = sh[SAD] + v * (s[S_ADM] - sh[SAD])
    sh[SGD] = sh[SGD] + v * (s[S_GDM] - sh[SGD])
    h = hp[H_IZF] * hp[H_RATE]
    sh[SGD] = sh[SGD] + hp[H_HCOMP] * h / hp[H_JDISK]


@kernel
def _swap_est(s):
    """Exchange the states of :data:`EST_STATES` with their estimate registers (its own
    inverse: twice restores both, bit for bit)."""
    for j in range(N_EST):
        i = _EST_IDX[j]
        x = s[i] * 1.0
        s[i] = s[S_EST0 + j]
        s[S_EST0 + j] = x


@kernel
def drive_friction_k(hp, rel_rate):
    """Eq. (29)'s gamma friction at the drive joint, on the wheel's rate relative to the
    mechanism ``gamma_dot - theta_dot`` (zero, exactly, with friction off)."""
    hw = hp[H_HW:H_HW + N_HW]
    return hw[HL.H_FRIC] * HK.friction_k(rel_rate, hw[HL.H_MUV_G], hw[HL.H_MUD_G],
                                         hw[HL.H_MUS_G], hw[HL.H_FRIC_D], hw[HL.H_FRIC_EPS])


@kernel
def yaw_friction_coefficient_k(hp, w):
    """The contact's yaw friction ``c_yaw`` with eq. (29)'s alpha friction added as its
    secant: ``F(w) / w = mu_v + (mu_d + (mu_s - mu_d) exp(-|w| / D)) / sqrt(w^2 + eps^2)``
    (finite at w = 0; F(w) is :func:`gyrover.hardware.kernels.friction_k`), w the wheel's
    spin about the vertical ``omega_D . N.z``."""
    hw = hp[H_HW:H_HW + N_HW]
    G = hw[HL.H_MUD_A] + (hw[HL.H_MUS_A] - hw[HL.H_MUD_A]) * exp_k(-np.abs(w) / hw[HL.H_FRIC_D])
    eps = hw[HL.H_FRIC_EPS]
    return hp[FP_C_YAW] + hw[HL.H_FRIC] * (hw[HL.H_MUV_A] + G / np.sqrt(w * w + eps * eps))


@kernel
def _plant_params(hp, s):
    """The plant's parameters (hp[:14]) with the yaw friction of eq. (29) in c_yaw."""
    p = hp[:len(PARAM_SYMBOLS)].copy()
    sb, cb = sincos_k(s[SB])
    p[FP_C_YAW] = yaw_friction_coefficient_k(hp, s[SAD] + s[SGD] * cb)
    return p


@kernel
def deriv_full_hw(pp, hp, s, u, ds):
    """:func:`deriv_full` with eq. (29) friction: the gamma entry at the drive joint
    (:func:`drive_friction_k`), the alpha entry at the contact about the vertical
    (:func:`yaw_friction_coefficient_k`)."""
    tau_d = s[S_TAU_D] - drive_friction_k(hp, s[SGD] - s[S_THD])
    mech_deriv_k(_plant_params(hp, s), s, tau_d, tilt_torque_k(hp, s), spin_torque_k(hp, s),
                 ds)
    ds[S_TAU_D] = 0.0 * s[S_TAU_D]
    ds[S_TAU_T] = 0.0 * s[S_TAU_T]
    _held(s, ds)


@kernel
def deriv_full_locked_hw(pp, hp, s, u, ds):
    """:func:`deriv_full_hw` with the tilt joint rigid."""
    tau_d = s[S_TAU_D] - drive_friction_k(hp, s[SGD] - s[S_THD])
    mech_deriv_locked_k(_plant_params(hp, s), s, tau_d, 0.0 * s[S_TAU_T],
                        spin_torque_k(hp, s), ds)
    ds[S_TAU_D] = 0.0 * s[S_TAU_D]
    ds[S_TAU_T] = 0.0 * s[S_TAU_T]
    _held(s, ds)


@kernel
def outputs_full_hw(pp, hp, s, u, ds, out):
    """:func:`outputs_full` under :func:`deriv_full_hw`."""
    deriv_full_hw(pp, hp, s, u, ds)
    _signals(hp, s, ds, out)


@kernel
def outputs_full_locked_hw(pp, hp, s, u, ds, out):
    """:func:`outputs_full` under :func:`deriv_full_locked_hw`."""
    deriv_full_locked_hw(pp, hp, s, u, ds)
    _signals(hp, s, ds, out)


@kernel
def _comp(s, hp):
    """Friction compensation (``friction_comp``, with friction on): the drive torque plus
    the eq. (29) model at the estimated relative rate, within the drive limit."""
    c = hp[H_HW + HL.H_COMP]
    s[S_TAU_D] = _clip(s[S_TAU_D] + c * drive_friction_k(hp, s[SGD] - s[S_THD]),
                       hp[H_DRIVE_MAX])


# The on-board loops on the estimates: the registers swapped in, the loop, the friction
# compensation, the true states swapped back (one kernel per loop, module-level so that
# robots pickle by reference).
@kernel
def sensed_none(t, s, u, hp):
    _swap_est(s)
    onboard_none(t, s, u, hp)  # no inputs: no friction compensation either
    _swap_est(s)


@kernel
def sensed_lqr(t, s, u, hp):
    _swap_est(s)
    onboard_lqr(t, s, u, hp)
    _comp(s, hp)
    _swap_est(s)


@kernel
def sensed_nonlinear(t, s, u, hp):
    _swap_est(s)
    onboard_nonlinear(t, s, u, hp)
    _comp(s, hp)
    _swap_est(s)


@kernel
def sensed_torque(t, s, u, hp):
    _swap_est(s)
    onboard_torque(t, s, u, hp)
    _comp(s, hp)
    _swap_est(s)


@kernel
def sensed_velocity(t, s, u, hp):
    _swap_est(s)
    onboard_velocity(t, s, u, hp)
    _comp(s, hp)
    _swap_est(s)


@kernel
def sensed_track(t, s, u, hp):
    _swap_est(s)
    onboard_track(t, s, u, hp)
    _comp(s, hp)
    _swap_est(s)


@kernel
def sensed_track_torque(t, s, u, hp):
    _swap_est(s)
    onboard_track_torque(t, s, u, hp)
    _comp(s, hp)
    _swap_est(s)


@kernel
def sensed_model(t, s, u, hp):
    _swap_est(s)
    onboard_model(t, s, u, hp)
    _comp(s, hp)
    _swap_est(s)


@kernel
def sensed_model_torque(t, s, u, hp):
    _swap_est(s)
    onboard_model_torque(t, s, u, hp)
    _comp(s, hp)
    _swap_est(s)


#: The on-board loops of :data:`ONBOARD` as a robot with realism runs them.
SENSED = {"none": sensed_none, "lqr": sensed_lqr, "nonlinear": sensed_nonlinear,
          "torque": sensed_torque, "velocity": sensed_velocity, "track": sensed_track,
          "track-torque": sensed_track_torque, "model": sensed_model,
          "model-torque": sensed_model_torque}

__all__ += ["NOT_FOR_FULL", "FullSensors", "check_full_realism", "observe_full_hw",
            "deriv_full_hw", "deriv_full_locked_hw", "outputs_full_hw", "outputs_full_locked_hw",
            "drive_friction_k", "yaw_friction_coefficient_k", "SENSED", "EST_STATES", "S_EST0",
            "N_EM"]
