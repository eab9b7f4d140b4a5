"""Gymnasium environments of the Gyrover: ``gyrover/Balance-v0``, ``Position-v0``,
``Line-v0`` (the paper's disk) and ``Stand-v0`` (the full robot, :mod:`gyrover.full`).

Registered when :mod:`gyrover` and :mod:`gymnasium` are both imported, in either order
(gyrover first: a one-shot import hook of :mod:`gyrover.interop._registry`; Gymnasium
1.x reads no plugin entry points), when this module is imported, or through
``gymnasium.make("gyrover:gyrover/Balance-v0")`` (which imports gyrover). Every
environment is stepped by :class:`gyrover.engine.step.BatchStep`, the engine's plant step
(for the full robot with its own end checks: lift-off, slip, tilt range, tilt rate).

Specification (the disk: Balance, Position, Line)
-------------------------------------------------
**Plant.** The rolling disk of Ou & Xu, eq. (1) (``Balance``: torques) or eq. (18)
(``Position``, ``Line``: rate commands), on the robot of ``realism`` (``"ideal"``: exact
state, instant actuators; ``"paper"``: the Sec. 7 hardware of :mod:`gyrover.hardware`:
sensors, estimator, motor limits and lag, friction). One env step is one control period
``control_period`` (default here 0.01 s, and 0.005 s with a realism: its encoder tracker
diverges at 10 ms; the plant is integrated with RK4 at a step of at
most ``max_step``, default 1 ms), exactly as :func:`gyrover.engine.simulate_batch` does
(the same plant step): the action is held (zero-order hold) over the period.

**Action space** ``Box(-a_max, a_max, (2,), float64)``, clipped to the box:

=====  ==================  ==============================================  =========
index  Balance             Position, Line                                  unit
=====  ==================  ==============================================  =========
0      u1 steering torque  u_alpha steering-rate command (alpha_dot)       N m, rad/s
1      u2 drive torque     u_gamma wheel-rate command (gamma_dot)          N m, rad/s
=====  ==================  ==============================================  =========

bounded by the motor limits of the realism settings: ``act_steer_torque_max``,
``act_drive_torque_max`` (3 N m each) or ``act_steer_rate_max`` (4 rad/s),
``act_drive_rate_max`` (20 rad/s); with ``realism="ideal"`` the same default limits.

**Observation** ``Box(-inf, inf, (8,), float64)``, chosen by ``obs``:

* ``"state"`` (default): the true state ``x, y`` (contact point A, m), ``alpha``
  (heading), ``beta`` (lean, pi/2 upright), ``gamma`` (rolling angle) [rad], ``alpha_dot,
  beta_dot, gamma_dot`` [rad/s]: :data:`gyrover.model.STATE_NAMES`;
* ``"estimate"``: the estimator's output, same layout (the true state on the ideal
  robot);
* ``"sensors"``: the raw readings ``gyro_yaw, gyro_roll, gyro_pitch`` [rad/s] (held at
  their rate), ``tilt_lean`` [rad] (held), ``enc_wheel`` [rad] (quantised), ``camera_x,
  camera_y`` [m] (contact point of the last camera frame delivered, the start position
  before the first), ``in_view`` (1 if that frame saw the robot). A sensor switched off,
  and every sensor on the ideal robot, reads the exact value.

**Reward** (each step, written out; ``e = beta - pi/2``, ``e_max = pi/2 - beta_min``,
``Tc = control_period``, ``d`` the distance of A to the goal after the step, ``d_prev``
before it):

* Balance: ``r = 1 - (e / e_max)^2 - 0.01 ((u1 / u1_max)^2 + (u2 / u2_max)^2)``;
* Position: ``r = (d_prev - d) + Tc [d <= goal_tolerance]`` (metres of progress, and
  Tc per step spent at the goal);
* Line: ``r = (d_prev - d) - Tc |e_line| + Tc [d <= goal_tolerance]``, ``d`` the
  distance to the line's end point P2 and ``e_line`` the distance to the line.

**Start state.** The scenario's initial state (the ``*0`` keys and the task defaults of
``gyrover keys``), perturbed by uniform noise drawn from the env's ``np_random``:
``beta0, beta_dot0`` by ``+-start_noise`` (0.05 rad, rad/s); Balance also ``alpha_dot0``
by ``+-start_noise`` and, unless ``gamma_dot0`` is given, ``gamma_dot0`` of the steady
turn at the perturbed start (eq. 15, beta_ddot(0) = 0); Position and Line ``x0, y0`` by
``+-start_noise_xy`` (0.5 m) and ``alpha0`` by ``+-start_noise_heading`` (0.3 rad). The
sensor-noise seed of the episode is drawn from ``np_random`` too.

**Termination**: a fall, beta leaving ``(beta_min, pi - beta_min)`` (or a non-finite
state). The observation and reward of the terminating step are those of the state at the
end of that control period (beta past the threshold:
:attr:`gyrover.engine.step.BatchStep.end_state`); after a non-finite step, of the last
finite state. ``info``: ``t``, ``fell``,
``non_finite``, ``distance_to_goal``, ``applied_action`` (the command as the robot's hold
applied it). **Truncation**: the scenario's ``duration`` (15 s Balance, 40 s Position, Line).

**Arguments** (``gymnasium.make`` kwargs): ``obs``, ``start_noise``, ``start_noise_xy``,
``start_noise_heading``, and every scenario key (``gyrover keys``: ``realism`` and its
settings, model ``m R Ix Iz g``, ``duration control_period max_step beta_min``, task keys
``goal_x goal_y goal_tolerance line_x2 line_y2``, the ``*0`` start keys). Controller
gains are refused (the agent is the controller).

**Seeding** (Gymnasium rules): ``reset(seed=s)`` seeds the env's generator; in a vector
env, env ``i`` gets ``s + i``, so vector env i and a single env seeded ``s + i`` run the
same episodes, bit for bit.

**Vector env** (``gymnasium.make_vec(..., vectorization_mode="vector_based")``): one
compiled call (:class:`gyrover.engine.step.BatchStep`: the engine's plant step, the same
kernels as :func:`gyrover.engine.simulate_batch`) steps all environments; autoreset in
next-step mode (the step after a termination or truncation resets that env and returns
its first observation, reward 0, not terminated, not truncated).

Specification of ``gyrover/Stand-v0`` (the full robot standing)
---------------------------------------------------------------
**Plant.** The full robot of :mod:`gyrover.full` (wheel, internal mechanism swinging by
theta, flywheel tilting by beta_a on its gimbal and spinning; parameters
:class:`gyrover.full.params.FullParams`), task ``stand``: stay upright at rest, on the
robot of ``realism`` (``"ideal"``: exact state, no joint friction; otherwise the disk's
sensors and estimator of :mod:`gyrover.hardware` on its 8 states, the full robot's own
swing, gimbal and flywheel encoders and joint trackers, eq. (29) friction at the drive
joint and the contact: :func:`gyrover.full.robot.observe_full_hw`, ``deriv_full_hw``; the
disk's actuator keys do not apply). The flywheel's spin motor is the robot's own speed
servo (to ``flywheel_rate``, 500 rad/s); the agent drives the two other motors, with no
friction compensation. One env step is one control period, default ``control_period =
0.002`` s (:data:`STAND_CONTROL_PERIOD`), 0.001 s with a realism
(:data:`STAND_CONTROL_PERIOD_HW`: the joint trackers diverge at 2 ms), the torques held
while RK4 integrates at ``max_step`` (default 2.5e-4 s: the gimbal's nutation is fast),
exactly as :func:`gyrover.full.run.simulate_full` does.

**Action space** ``Box(-a_max, a_max, (2,), float64)``, clipped to the box
(:data:`STAND_ACTION_NAMES`):

=====  =========  =============================================  ==========================
index  name       torque                                         bound (FullParams default)
=====  =========  =============================================  ==========================
0      ``tau_d``  drive motor, between wheel and mechanism       ``drive_torque_max`` (2)
1      ``tau_t``  tilt motor, between mechanism and gimbal       ``tilt_torque_max`` (5)
=====  =========  =============================================  ==========================

in N m.

**Observation** ``Box(-inf, inf, (14,), float64)``, the mechanical state
:data:`STAND_OBS_NAMES` (:data:`gyrover.full.model.FULL_STATE_NAMES`), chosen by ``obs``:
``"state"`` (default) the true one; ``"estimate"`` the robot's estimate of it (the disk's
estimator for the first 8, the joint trackers for theta, beta_a and their rates, the
flywheel encoder's last reading for gamma_a and its count rate for gamma_a_dot; the true
state on the ideal robot). ``obs="sensors"``: ``Box(-inf, inf, (11,), float64)``, the raw
readings :data:`STAND_SENSOR_NAMES`: the disk's eight of Balance-v0 (gyros, tilt sensor,
wheel encoder, camera), then the swing (theta), gimbal (beta_a) and flywheel (gamma_a)
encoders [rad], quantised to their counts (``enc_swing_cpr``, ``enc_gimbal_cpr``,
``enc_fly_cpr``; the swing and gimbal encoders switched with ``enc``); on the ideal robot
the exact values.

=======  =======================================  ===============================  =====
index    name                                     meaning                          unit
=======  =======================================  ===============================  =====
0, 1     ``x, y``                                 contact point A                  m
2        ``alpha``                                heading                          rad
3        ``beta``                                 lean (pi/2 upright)              rad
4        ``gamma``                                wheel rolling angle              rad
5, 6, 7  ``alpha_dot, beta_dot, gamma_dot``       their rates                      rad/s
8        ``theta``                                swing of the mechanism           rad
9        ``beta_a``                               flywheel tilt (gimbal angle)     rad
10       ``gamma_a``                              flywheel spin (to the gimbal)    rad
11-13    ``theta_dot, beta_a_dot, gamma_a_dot``   their rates                      rad/s
=======  =======================================  ===============================  =====

**Reward** (each step, on the state after it and the clipped action; ``e = beta -
pi/2``, ``e_max = pi/2 - beta_min``): ``r = 1 - (e / e_max)^2 - 0.1 ((beta_a - beta_a0) /
tilt_max)^2 - 0.01 ((tau_d / tau_d_max)^2 + (tau_t / tau_t_max)^2)``.

**Start state.** The scenario's (``gyrover keys stand --robot full``: beta0 = pi/2 + 0.05,
at rest, flywheel at its rate, tilt ``beta_a0``), ``beta0`` and ``beta_dot0`` perturbed by
uniform noise of ``+-start_noise`` (0.05 rad, rad/s) drawn from the env's ``np_random``,
and the episode's sensor-noise seed too.

**Termination**: a fall (beta leaves ``(beta_min, pi - beta_min)``), a non-finite state,
or one of the robot's own end checks (:data:`gyrover.full.robot.END_REASONS`): lift-off
(normal force <= 0), slip (friction use > mu), tilt range (``|beta_a| > tilt_max``), tilt
rate (``|beta_a_dot| > tilt_rate_max``). The robot's checks run at the sample, on the
state with the new torques held, before it is integrated (as in the engine's rollout): a
step they end does not advance the clock and its observation is that state. ``info``:
``t``, ``fell``, ``non_finite``, ``end_reason`` (``""`` while running, else ``"fell"``,
``"non_finite"`` or the robot's reason), ``applied_action``. **Truncation**: ``duration``
(20 s). Zero torques end by "tilt rate" within a second (the free gimbal precesses).

**Arguments**: ``obs``, ``start_noise``, and every scenario key of the full robot's
``stand`` (its model keys: the fields of FullParams; ``realism`` and the settings that
apply to the full robot, with its encoders' ``enc_swing_cpr``, ``enc_gimbal_cpr``,
``est_joint_bandwidth``; ``duration control_period max_step beta_min``; the ``*0`` start
keys with ``theta0``, ``theta_dot0``, ``beta_a_dot0``), except gains, ``h_comp`` and
``inner_loop`` (they configure laws and loops the agent replaces). Seeding, vector env and
autoreset as above.

**A policy**: :class:`StandLQRPolicy`, the standstill LQR of :mod:`gyrover.full.control`
on the observation; under it the env reproduces ``gyrover run stand --controller lqr
--robot full`` bit for bit, and the robot stands. That LQR is a continuous-time design:
sampled at 10 ms it ends by "tilt rate" within 0.1 s, at 5 ms it settles into a limit
cycle on the tilt torque limit, at 2 ms it settles; with realism = paper at 1 ms it
stands on the true state and on the estimate (tests/test_gym_stand.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .._jit import kernel
from ..engine.spec import R_DURATION, R_FELL, R_NON_FINITE
from ..full.model import FULL_STATE_NAMES, N_MECH
from ..full.robot import H_DRIVE_MAX, H_TILT_TMAX, S_TAU_D, S_TAU_T
from ..model import UA, UG
from ..tasks import GOAL_TOLERANCE
from ._registry import register_envs

__all__ = ["GyroverEnv", "GyroverVectorEnv", "BalanceEnv", "PositionEnv", "LineEnv",
           "StandEnv", "BalanceVectorEnv", "PositionVectorEnv", "LineVectorEnv",
           "StandVectorEnv", "ENVS", "register_envs", "SENSOR_NAMES", "ControllerPolicy",
           "StandLQRPolicy", "STAND_OBS_NAMES", "STAND_SENSOR_NAMES", "STAND_ACTION_NAMES",
           "hold_motor_torques", "STAND_CONTROL_PERIOD", "STAND_CONTROL_PERIOD_HW",
           "ENV_CONTROL_PERIOD_HW"]

SENSOR_NAMES: tuple[str, ...] = ("gyro_yaw", "gyro_roll", "gyro_pitch", "tilt_lean",
                                 "enc_wheel", "camera_x", "camera_y", "in_view")
OBS_KINDS = ("state", "estimate", "sensors")
#: Env-level arguments (all else are scenario keys).
ENV_KEYS = ("obs", "start_noise", "start_noise_xy", "start_noise_heading", "threads",
            "render_mode")
#: Default control period of the environments [s] (the engine's default is 1 ms).
ENV_CONTROL_PERIOD = 0.01
#: ... and with a realism: the estimator's encoder tracker (``est_enc_bandwidth`` 100 rad/s)
#: diverges at 10 ms (w dt = 1, beyond :data:`gyrover.hardware.settings.TRACKER3_MAX_WDT`:
#: the estimates reached 1e30 within 0.5 s); at 5 ms it is stable.
ENV_CONTROL_PERIOD_HW = 0.005
#: Default control period of ``Stand-v0`` [s]: the standstill LQR (a continuous-time
#: design) sampled at 10 ms ends by "tilt rate" within 0.1 s, at 5 ms it falls into a
#: limit cycle on the tilt torque limit, at 2 ms it settles (tests/test_gym_stand.py).
STAND_CONTROL_PERIOD = 0.002
#: ... and with a realism (sensors and estimator): the full robot's joint trackers (third
#: order, ``est_joint_bandwidth`` 300 rad/s) diverge at a 2 ms sample period (w dt = 0.6,
#: beyond :data:`gyrover.hardware.settings.TRACKER3_MAX_WDT`: the scenario is refused), at
#: 1 ms they are stable.
STAND_CONTROL_PERIOD_HW = 0.001
#: Stand-v0's observation (obs="state"): the full robot's 14 mechanical states.
STAND_OBS_NAMES: tuple[str, ...] = FULL_STATE_NAMES
#: Stand-v0's observation with obs="sensors": the disk's readings, then the swing,
#: gimbal and flywheel encoders [rad] (quantised to their counts).
STAND_SENSOR_NAMES: tuple[str, ...] = (*SENSOR_NAMES, "enc_swing", "enc_gimbal",
                                       "enc_flywheel")
#: Stand-v0's action: the drive and tilt motor torques [N m] (the spin motor is the robot's
#: own speed servo).
STAND_ACTION_NAMES: tuple[str, ...] = ("tau_d", "tau_t")
A_TAU_D, A_TAU_T = UA, UG  # the action's slots in the engine's command vector


@dataclass(frozen=True)
class _EnvDef:
    task: str
    controller: str  # a law of the task's plant kind: resolves the plant and the keys


#: Environment ids -> task (ids registered by :mod:`gyrover.interop._registry`).
ENVS: dict[str, _EnvDef] = {
    "gyrover/Balance-v0": _EnvDef("balance", "paper"),
    "gyrover/Position-v0": _EnvDef("position", "paper"),
    "gyrover/Line-v0": _EnvDef("line", "paper"),
    # the full robot; "none" resolves the keys without gains (the agent is the controller)
    "gyrover/Stand-v0": _EnvDef("stand", "none"),
}


@kernel
def hold_motor_torques(t, s, u, hp):
    """Stand-v0's on-board loop (the robot's ``on_sample``): the agent's action
    ``(tau_d, tau_t)`` held as the drive and tilt motor torques until the next sample,
    clipped to ``drive_torque_max`` and ``tilt_torque_max``; ``u`` becomes the torques as
    applied. (The spin motor stays the robot's speed servo, in its ``deriv``.)"""
    s[S_TAU_D] = np.minimum(np.maximum(u[A_TAU_D], -hp[H_DRIVE_MAX]), hp[H_DRIVE_MAX])
    s[S_TAU_T] = np.minimum(np.maximum(u[A_TAU_T], -hp[H_TILT_TMAX]), hp[H_TILT_TMAX])
    u[A_TAU_D] = s[S_TAU_D]
    u[A_TAU_T] = s[S_TAU_T]


def _at_default_period(load, has_hardware, task: str, controller: str, keys: dict,
                       ideal: float, hardware: float):
    """The scenario ``load(task, controller, overrides=keys)``; without a ``control_period``
    in ``keys``, at the env's default (written into ``keys``): ``hardware`` with a realism
    (the estimators' trackers are refused at the longer ``ideal``), else ``ideal``. The
    first load is at ``hardware``, valid either way, since the realism is known only then."""
    if "control_period" in keys:
        return load(task, controller, overrides=keys)
    keys["control_period"] = hardware
    sc = load(task, controller, overrides=keys)
    if has_hardware(sc):
        return sc
    keys["control_period"] = ideal
    return load(task, controller, overrides=keys)


def _core(task: str, controller: str, n: int, **kwargs: Any):
    """The shared core of ``n`` environments of ``task`` (single env: ``n = 1``)."""
    return (_StandCore if task == "stand" else _Core)(task, controller, n, **kwargs)


def _disk_readings(S8: np.ndarray, hp: np.ndarray, em: np.ndarray, t: np.ndarray,
                   start_xy: np.ndarray, hardware: bool) -> np.ndarray:
    """The disk's raw readings (:data:`SENSOR_NAMES`), (n, 8), of n robots whose disk
    states are ``S8`` (n, 8), hardware parameters ``hp`` and estimator memory ``em``
    (rows; the layout of :mod:`gyrover.hardware.layout`) at times ``t``; ``start_xy``
    is the camera reading before the first frame. Without hardware: the exact values."""
    from ..hardware import kernels as hk
    from ..hardware import layout as L

    n = S8.shape[0]
    S = np.ascontiguousarray(S8.T)
    HP, EM = hp.T, em.T
    wz, wx, wy = hk.gyro_true_k(S)
    lean = hk.tilt_true_k(S, HP[L.H_SLOPE] if hardware else 0.0,
                          HP[L.H_SLOPE_DIR] if hardware else 0.0)
    out = np.empty((n, 8))
    if not hardware:
        out[:] = np.stack([wz, wx, wy, lean, S[4], S[0], S[1], np.ones(n)], -1)
        return out
    g_on, t_on = HP[L.H_GYRO] > 0.5, HP[L.H_TILT] > 0.5
    enc = np.where(HP[L.H_ENC] > 0.5, hk.encoder_reading_k(S[4], HP[L.H_ENC_CPR]), S[4])
    # the last camera frame delivered: not pending, exposure + latency passed
    slots = np.arange(L.CAM_BUF)
    base = L.E_CAM0 + L.CAM_SLOT * slots
    zx, zy = EM[base], EM[base + 1]
    t_exp, pending = EM[base + 4], EM[base + 5] > 0.5
    # a slot never written holds zeros (the frame of sample 0 has t_exp = 0, not z = 0)
    written = np.any(EM[base[:, None] + np.arange(4)[None, :]] != 0, axis=1)
    delivered = (~pending) & written & (t_exp + HP[L.H_CAM_LAT] <= t + 1e-9)
    last = np.where(delivered, t_exp, -np.inf)
    j = np.argmax(last, axis=0)
    have = np.isfinite(last[j, np.arange(n)])
    cx = np.where(have, zx[j, np.arange(n)], start_xy[:, 0])
    cy = np.where(have, zy[j, np.arange(n)], start_xy[:, 1])
    c_on = HP[L.H_CAM] > 0.5
    out[:, 0] = np.where(g_on, EM[L.E_GZ], wz)
    out[:, 1] = np.where(g_on, EM[L.E_GX], wx)
    out[:, 2] = np.where(g_on, EM[L.E_GY], wy)
    out[:, 3] = np.where(t_on, EM[L.E_TILT], lean)
    out[:, 4] = enc
    out[:, 5] = np.where(c_on, cx, S[0])
    out[:, 6] = np.where(c_on, cy, S[1])
    out[:, 7] = np.where(c_on, have.astype(float), 1.0)
    return out


class _Cores:
    """What the cores share: per-env generators, the masked reset through
    ``_start(i) -> (state, noise seed)`` and the engine's BatchStep ``bs``."""

    n: int
    rngs: list
    bs: Any

    def seed(self, seeds: list[int | None]) -> None:
        for i, sd in enumerate(seeds):
            if sd is not None:
                self.rngs[i] = seeding.np_random(int(sd))[0]

    def _start(self, i: int) -> tuple[np.ndarray, np.uint64]:
        raise NotImplementedError

    def reset(self, mask: np.ndarray) -> None:
        s0 = np.zeros_like(self.bs.state)
        seeds = np.zeros(self.n, dtype=np.uint64)
        for i in np.flatnonzero(mask):
            s0[i], seeds[i] = self._start(int(i))
        self.bs.reset(s0, mask, seeds=seeds)
        self._after_reset(mask)

    def _after_reset(self, mask: np.ndarray) -> None:
        pass

    def close(self) -> None:
        self.bs.close()


class _Core(_Cores):
    """N environments of one task, stepped together (shared by the single and vector env)."""

    def __init__(self, task: str, controller: str, n: int, *, obs: str = "state",
                 start_noise: float = 0.05, start_noise_xy: float = 0.5,
                 start_noise_heading: float = 0.3, threads: int | None = None,
                 **keys: Any) -> None:
        from ..control.balance import steady_turn_gamma_dot
        from ..engine.step import BatchStep
        from ..hardware import Realism
        from ..scenario import load_scenario
        from ..sim import ideal_robot

        if obs not in OBS_KINDS:
            raise ValueError(f"obs must be one of {', '.join(OBS_KINDS)}, got {obs!r}")
        for name, v in (("start_noise", start_noise), ("start_noise_xy", start_noise_xy),
                        ("start_noise_heading", start_noise_heading)):
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        keys = dict(keys)
        sc = _at_default_period(load_scenario, lambda sc: sc.robot is not None, task,
                                controller, keys, ENV_CONTROL_PERIOD, ENV_CONTROL_PERIOD_HW)
        gain_keys = set(sc.controller.gains.model_fields) & set(keys)
        if gain_keys:
            raise ValueError(f"unknown key {sorted(gain_keys)[0]!r}: controller gains do not "
                             "apply to an environment (the agent is the controller)")
        if not sc.sim.control_period > 0:
            raise ValueError("an environment needs control_period > 0 (one step per period)")
        self.sc, self.task, self.n, self.obs_kind = sc, task, int(n), obs
        self.kind = sc.controller.plant
        self.robot = sc.robot if sc.robot is not None else ideal_robot(self.kind)
        self.hardware = sc.robot is not None
        real = sc.realism if sc.realism is not None else Realism()
        if self.kind == "torque":
            self.a_max = np.array([real.act_steer_torque_max, real.act_drive_torque_max])
        else:
            self.a_max = np.array([real.act_steer_rate_max, real.act_drive_rate_max])
        s = sc.sim
        self.Tc = s.control_period
        self.n_ctrl = int(round(s.duration / s.control_period))
        self.beta_min = s.beta_min
        self.e_max = 0.5 * math.pi - s.beta_min
        self.tol = float(sc.values.get("goal_tolerance") or GOAL_TOLERANCE)
        self.noise = (float(start_noise), float(start_noise_xy), float(start_noise_heading))
        self.steady_gd = task == "balance" and "gamma_dot0" not in keys
        self._steady_turn = steady_turn_gamma_dot
        n_ = self.n
        # the plant half of the closed loop, all envs in one compiled call
        self.bs = BatchStep(self.robot, plant_params=sc.params.as_array(), n=n_,
                            hw_params=self.robot.hp, control_period=self.Tc,
                            max_step=s.max_step, beta_min=self.beta_min, threads=threads)
        self.D = np.zeros(n_)  # distance to the goal after the last step
        self.start_xy = np.zeros((n_, 2))  # the camera reading before the first frame
        self.rngs = [seeding.np_random(None)[0] for _ in range(n_)]
        self.n_obs = 8

    # -------------------------------------------------------------- episodes
    def _start(self, i: int) -> tuple[np.ndarray, np.uint64]:
        v = self.sc.s0.copy()
        rng = self.rngs[i]
        d = rng.uniform(-1.0, 1.0, size=6)
        sn, sxy, sh = self.noise
        v[3] += sn * d[0]
        v[6] += sn * d[1]
        if self.task == "balance":
            v[5] += sn * d[2]
            if self.steady_gd:
                v[7] = self._steady_turn(self.sc.params, v[3], v[5])
        else:
            v[0] += sxy * d[3]
            v[1] += sxy * d[4]
            v[2] += sh * d[5]
        v[3] = min(max(v[3], self.beta_min + 1e-9), math.pi - self.beta_min - 1e-9)
        return self.robot.initial_state(v), np.uint64(rng.integers(0, 2**63))

    def _after_reset(self, mask: np.ndarray) -> None:
        self.D[mask] = self._distance()[mask]
        self.start_xy[mask] = self.bs.state[mask, :2]

    @property
    def S(self) -> np.ndarray:
        """Each env's state as observed: after a fall the state past the threshold (the
        engine keeps the last valid one), after a non-finite step the last finite one."""
        bs = self.bs
        return np.where((bs.status == R_FELL)[:, None], bs.end_state, bs.state)

    def _distance(self) -> np.ndarray:
        dist = self.sc.task.distance
        if dist is None:
            return np.zeros(self.n)
        return np.asarray(dist(np.ascontiguousarray(self.S[:, :8].T), self.sc.ref),
                          dtype=float) * np.ones(self.n)

    def step(self, actions: np.ndarray, active: np.ndarray):
        """Step the active envs; returns (rewards, terminated, truncated) for all."""
        a = np.clip(np.asarray(actions, dtype=float).reshape(self.n, 2), -self.a_max,
                    self.a_max)
        self.bs.step(np.where(active[:, None], a, 0.0), active)
        d_prev = self.D.copy()
        d = self._distance()
        s = self.S
        if self.task == "balance":
            e = s[:, 3] - 0.5 * math.pi
            r = 1.0 - (e / self.e_max) ** 2 - 0.01 * np.sum((a / self.a_max) ** 2, axis=1)
        else:
            r = (d_prev - d) + self.Tc * (d <= self.tol)
            if self.task == "line":
                from ..tasks.line import line_offset_k

                off = np.abs(line_offset_k(np.ascontiguousarray(s[:, :8].T), self.sc.ref))
                r = r - self.Tc * off
        self.D[active] = d[active]
        term = (self.bs.status != R_DURATION) & active  # a fall, or a non-finite state
        trunc = (self.bs.k >= self.n_ctrl) & active & ~term
        r = np.where(active, r, 0.0)
        return r, term, trunc

    # ---------------------------------------------------------- observations
    def observations(self) -> np.ndarray:
        if self.obs_kind == "state":
            return self.S[:, :8].copy()
        if self.obs_kind == "estimate":
            return self.bs.obs.copy()
        return self._sensors()

    def _sensors(self) -> np.ndarray:
        return _disk_readings(self.S[:, :8], self.bs.hp, self.bs.em, self.bs.t,
                              self.start_xy, self.hardware)

    def infos(self) -> dict[str, np.ndarray]:
        st = self.bs.status
        return {"t": self.bs.t, "fell": st == R_FELL, "non_finite": st == R_NON_FINITE,
                "distance_to_goal": self.D.copy(), "applied_action": self.bs.applied.copy()}


class _StandCore(_Cores):
    """N environments of the full robot standing (``gyrover/Stand-v0``), stepped together.

    The robot is the full robot of :mod:`gyrover.full.robot` (spin servo on; ideal, or
    with the realism's sensors, estimator and friction) with :func:`hold_motor_torques` as
    its on-board loop: the agent gives the motor torques. Same interface as
    :class:`_Core`.
    """

    #: scenario keys of the full robot that do not apply: they configure the on-board loop
    #: that realises a disk law's commands, and here the agent gives the motor torques
    NOT_FOR_STAND = ("h_comp", "inner_loop")

    def __init__(self, task: str, controller: str, n: int, *, obs: str = "state",
                 start_noise: float = 0.05, threads: int | None = None, **keys: Any) -> None:
        from ..engine.step import BatchStep
        from ..full import robot as FR
        from ..full.run import load_full_scenario
        from ..model import SG
        from ..robot import Robot

        if obs not in OBS_KINDS:
            raise ValueError(f"obs must be one of {', '.join(OBS_KINDS)}, got {obs!r}")
        if isinstance(start_noise, bool) or not isinstance(start_noise, int | float) or not (
                math.isfinite(start_noise) and start_noise >= 0):
            raise ValueError(f"start_noise must be a finite number >= 0, got {start_noise!r}")
        keys = dict(keys)
        bad = sorted(set(keys) & set(self.NOT_FOR_STAND))
        if bad:
            raise ValueError(f"{bad[0]}: does not apply to gyrover/Stand-v0 (the agent gives "
                             "the motor torques, no on-board loop realises a disk law)")
        sc = _at_default_period(load_full_scenario, lambda sc: sc.full.realism is not None,
                                task, controller, keys, STAND_CONTROL_PERIOD,
                                STAND_CONTROL_PERIOD_HW)
        fp, real = sc.full.params, sc.full.realism
        s = sc.sim
        self.sc, self.task, self.n, self.obs_kind = sc, task, int(n), obs
        self.fp, self.hardware = fp, real is not None
        self.Tc = s.control_period
        self.n_ctrl = int(round(s.duration / s.control_period))
        self.beta_min = s.beta_min
        self.e_max = 0.5 * math.pi - s.beta_min
        self.tilt0, self.tilt_max = fp.beta_a0, fp.tilt_max
        self.noise = float(start_noise)
        self.a_max = np.array([fp.drive_torque_max, fp.tilt_torque_max])
        self.n_obs = len(STAND_SENSOR_NAMES) if obs == "sensors" else N_MECH
        hp = FR.hp_vector(fp, spin_on=True, tilt_servo=False, gamma_ref=float(sc.s0[SG]),
                          period=self.Tc, realism=real, sensors=sc.full.sensors)
        locked = fp.tilt_locked
        if real is None:  # exact state, no joint friction
            deriv = FR.deriv_full_locked if locked else FR.deriv_full
            outputs = FR.outputs_full_locked if locked else FR.outputs_full
            observe, n_em, name = FR.observe_full, 1, "full/agent"
        else:  # the disk's sensors and estimator, eq. (29) friction, its own encoders
            deriv = FR.deriv_full_locked_hw if locked else FR.deriv_full_hw
            outputs = FR.outputs_full_locked_hw if locked else FR.outputs_full_hw
            observe, n_em = FR.observe_full_hw, FR.N_EM
            name = f"full/agent/{real.label()}"
        self.robot = Robot(name, "torque", deriv, on_sample=hold_motor_torques,
                           observe=observe, hp=hp, n_state=FR.N_STATE, n_em=n_em,
                           continuous_ok=False, output_names=FR.OUTPUT_NAMES, outputs=outputs,
                           end_reasons=FR.END_REASONS, check=FR.check_full)
        # where the estimate observation reads: the estimator's registers of the full
        # state (gyrover.full.robot.EST_STATES), the flywheel encoder's last reading
        est = {n: FR.S_EST0 + j for j, n in enumerate(FR.EST_STATES)}
        self._est_cols = [est[n] for n in STAND_OBS_NAMES[8:] if n in est]
        self._e_fly = FR.E_FLY_COUNT
        # the raw readings: the disk's (its hardware slots), then the joint encoders
        self._hw = slice(FR.H_HW, FR.H_HW + FR.N_HW)
        self._cpr = (FR.H_SWING_CPR, FR.H_GIMBAL_CPR, FR.H_FLY_CPR)
        self.start_xy = np.zeros((self.n, 2))  # the camera reading before the first frame
        # the plant half of the closed loop with the robot's end checks, in one call
        self.bs = BatchStep(self.robot, plant_params=sc.params.as_array(), n=self.n,
                            control_period=self.Tc, max_step=s.max_step,
                            beta_min=self.beta_min, threads=threads)
        self.rngs = [seeding.np_random(None)[0] for _ in range(self.n)]

    def _start(self, i: int) -> tuple[np.ndarray, np.uint64]:
        v = self.sc.s0.copy()  # the full robot's initial state (gyrover.full.robot)
        rng = self.rngs[i]
        d = rng.uniform(-1.0, 1.0, size=2)
        v[3] += self.noise * d[0]
        v[6] += self.noise * d[1]
        v[3] = min(max(v[3], self.beta_min + 1e-9), math.pi - self.beta_min - 1e-9)
        return v, np.uint64(rng.integers(0, 2**63))

    @property
    def S(self) -> np.ndarray:
        """Each env's state as observed (see :attr:`_Core.S`; a robot's own end: the
        held state that ended it)."""
        bs = self.bs
        return np.where((bs.status == R_FELL)[:, None], bs.end_state, bs.state)

    def step(self, actions: np.ndarray, active: np.ndarray):
        a = np.clip(np.asarray(actions, dtype=float).reshape(self.n, 2), -self.a_max,
                    self.a_max)
        self.bs.step(np.where(active[:, None], a, 0.0), active)
        s = self.S
        e = s[:, 3] - 0.5 * math.pi
        tilt = (s[:, STAND_OBS_NAMES.index("beta_a")] - self.tilt0) / self.tilt_max
        r = 1.0 - (e / self.e_max) ** 2 - 0.1 * tilt ** 2 \
            - 0.01 * np.sum((a / self.a_max) ** 2, axis=1)
        term = (self.bs.status != R_DURATION) & active  # a fall, the robot's end, non-finite
        trunc = (self.bs.k >= self.n_ctrl) & active & ~term
        r = np.where(active, r, 0.0)
        return r, term, trunc

    def _after_reset(self, mask: np.ndarray) -> None:
        self.start_xy[mask] = self.bs.state[mask, :2]

    def observations(self) -> np.ndarray:
        S = self.S
        if self.obs_kind == "sensors":
            return self._sensors(S)
        if self.obs_kind == "state" or not self.hardware:  # the ideal robot: exact
            return S[:, :N_MECH].copy()
        out = np.empty((self.n, N_MECH))
        out[:, :8] = self.bs.obs  # the disk's estimator (gyrover.hardware)
        c = self._est_cols  # theta, beta_a, then (gamma_a) the rates
        out[:, 8:10] = S[:, c[:2]]
        out[:, 10] = self.bs.em[:, self._e_fly]  # gamma_a: the flywheel encoder's reading
        out[:, 11:] = S[:, c[2:]]
        return out

    def _sensors(self, S: np.ndarray) -> np.ndarray:
        from ..full.model import S_BA, S_GA, S_TH
        from ..hardware import kernels as hk
        from ..hardware import layout as L

        hp = self.bs.hp
        out = np.empty((self.n, len(STAND_SENSOR_NAMES)))
        out[:, :8] = _disk_readings(S[:, :8], hp[:, self._hw], self.bs.em, self.bs.t,
                                    self.start_xy, self.hardware)
        q = S[:, [S_TH, S_BA, S_GA]]
        if not self.hardware:
            out[:, 8:] = q
            return out
        on = hp[:, self._hw][:, L.H_ENC] > 0.5  # the disk's encoder switch: the joints' too
        for c, (col, cpr) in enumerate(zip((8, 9), self._cpr[:2], strict=True)):
            out[:, col] = np.where(on, hk.encoder_reading_k(q[:, c], hp[:, cpr]), q[:, c])
        out[:, 10] = self.bs.em[:, self._e_fly]  # the flywheel encoder: always counted
        return out

    def infos(self) -> dict[str, np.ndarray]:
        st = self.bs.status
        return {"t": self.bs.t, "fell": st == R_FELL, "non_finite": st == R_NON_FINITE,
                "end_reason": self.bs.end_reason, "applied_action": self.bs.applied.copy()}



def _spaces(core) -> tuple[spaces.Box, spaces.Box]:
    obs = spaces.Box(-np.inf, np.inf, shape=(core.n_obs,), dtype=np.float64)
    act = spaces.Box(-core.a_max, core.a_max, shape=(2,), dtype=np.float64)
    return obs, act


class GyroverEnv(gym.Env):
    """One Gyrover environment (the specification is the module docstring)."""

    metadata = {"render_modes": []}
    env_id = ""

    def __init__(self, task: str, controller: str, render_mode: str | None = None,
                 **kwargs: Any) -> None:
        if render_mode is not None:
            raise ValueError("no render mode: use `gyrover animate` on a recorded run")
        self._core = _core(task, controller, 1, **kwargs)
        self.observation_space, self.action_space = _spaces(self._core)
        self.render_mode = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        c = self._core
        if seed is not None:
            c.seed([seed])
        c.reset(np.ones(1, dtype=bool))
        self._np_random = c.rngs[0]  # env.np_random is the generator the starts come from
        return c.observations()[0], {k: v[0] for k, v in c.infos().items()}

    def step(self, action):
        c = self._core
        r, term, trunc = c.step(np.asarray(action, dtype=float)[None], np.ones(1, dtype=bool))
        return (c.observations()[0], float(r[0]), bool(term[0]), bool(trunc[0]),
                {k: v[0] for k, v in c.infos().items()})

    def close(self) -> None:
        self._core.close()


class GyroverVectorEnv(VectorEnv):
    """``num_envs`` Gyrover environments stepped by one compiled call (module docstring)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, task: str, controller: str, num_envs: int = 1,
                 render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None:
            raise ValueError("no render mode: use `gyrover animate` on a recorded run")
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.num_envs = num_envs
        self._core = _core(task, controller, num_envs, **kwargs)
        self.single_observation_space, self.single_action_space = _spaces(self._core)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self.render_mode = None

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict | None = None):
        c = self._core
        if seed is not None:
            seeds = ([seed + i for i in range(self.num_envs)] if isinstance(seed, int)
                     else list(seed))
            if len(seeds) != self.num_envs:
                raise ValueError(f"need {self.num_envs} seeds, got {len(seeds)}")
            c.seed(seeds)
            self._np_random, self._np_random_seed = seeding.np_random(
                seed if isinstance(seed, int) else None)
        everyone = np.ones(self.num_envs, dtype=bool)
        c.reset(everyone)
        self._autoreset[:] = False
        return c.observations(), self._infos(everyone)

    def _infos(self, mask: np.ndarray) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for k, v in self._core.infos().items():
            out[k] = v
            out[f"_{k}"] = mask.copy()
        return out

    def step(self, actions):
        c = self._core
        again = self._autoreset.copy()
        if again.any():
            c.reset(again)
        r, term, trunc = c.step(actions, ~again)
        self._autoreset = term | trunc
        return (c.observations(), r, term, trunc, self._infos(np.ones(self.num_envs, bool)))

    def close_extras(self, **kwargs: Any) -> None:
        self._core.close()


def _single(task: str, controller: str, env_id: str):
    class _E(GyroverEnv):
        __doc__ = f"``{env_id}``: " + (GyroverEnv.__doc__ or "")

        def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
            super().__init__(task, controller, render_mode=render_mode, **kwargs)

    return _E


def _vector(task: str, controller: str, env_id: str):
    class _V(GyroverVectorEnv):
        __doc__ = f"``{env_id}`` (vector): " + (GyroverVectorEnv.__doc__ or "")

        def __init__(self, num_envs: int = 1, render_mode: str | None = None,
                     **kwargs: Any) -> None:
            super().__init__(task, controller, num_envs=num_envs, render_mode=render_mode,
                             **kwargs)

    return _V


BalanceEnv = _single("balance", "paper", "gyrover/Balance-v0")
PositionEnv = _single("position", "paper", "gyrover/Position-v0")
LineEnv = _single("line", "paper", "gyrover/Line-v0")
StandEnv = _single("stand", "none", "gyrover/Stand-v0")
BalanceVectorEnv = _vector("balance", "paper", "gyrover/Balance-v0")
PositionVectorEnv = _vector("position", "paper", "gyrover/Position-v0")
LineVectorEnv = _vector("line", "paper", "gyrover/Line-v0")
StandVectorEnv = _vector("stand", "none", "gyrover/Stand-v0")
for _c, _n in ((BalanceEnv, "BalanceEnv"), (PositionEnv, "PositionEnv"), (LineEnv, "LineEnv"),
               (BalanceVectorEnv, "BalanceVectorEnv"), (PositionVectorEnv, "PositionVectorEnv"),
               (LineVectorEnv, "LineVectorEnv"), (StandEnv, "StandEnv"),
               (StandVectorEnv, "StandVectorEnv")):
    _c.__name__ = _c.__qualname__ = _n


class ControllerPolicy:
    """A gyrover control law used as a policy on observations of kind ``"state"`` or
    ``"estimate"`` (the law's own input), one row per env.

    The law's memory is initialised at the first call after :meth:`reset` (as the engine
    does at sample 0); call :meth:`reset` with the env's reset mask (vector envs: the
    envs that were reset).
    """

    def __init__(self, task: str, name: str, num_envs: int = 1, *, params=None,
                 gains=None, ref: np.ndarray | None = None, control_period: float | None = None
                 ) -> None:
        from ..control import get_controller
        from ..params import Params

        self.c = get_controller(task, name)
        self.pc = (params or Params()).as_array()
        self.g = self.c.gain_vector(gains)
        self.ref = np.zeros(1) if ref is None else np.asarray(ref, dtype=float)
        self.n = num_envs
        self.cs = np.zeros((self.c.n_memory, num_envs))
        self.fresh = np.ones(num_envs, dtype=bool)
        self.k = np.zeros(num_envs, dtype=np.int64)
        self.Tc = control_period or ENV_CONTROL_PERIOD

    def reset(self, mask: np.ndarray | None = None) -> None:
        m = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        self.fresh |= m
        self.k[m] = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        sh = np.ascontiguousarray(np.atleast_2d(obs).T)
        pc = np.repeat(self.pc[:, None], self.n, 1)
        g = np.repeat(self.g[:, None], self.n, 1)
        rf = np.repeat(self.ref[:, None], self.n, 1)
        if self.fresh.any():
            cs0 = self.cs.copy()
            self.c.init(sh, pc, g, rf, cs0)
            self.cs[:, self.fresh] = cs0[:, self.fresh]
            self.fresh[:] = False
        u = np.zeros((2, self.n))
        with np.errstate(all="ignore"):
            self.c.law(self.k * self.Tc, sh, pc, g, rf, self.cs, u)
        self.k += 1
        return u.T.copy()


register_envs()


class StandLQRPolicy:
    """The full robot's standstill LQR (:func:`gyrover.full.control.lqr_gain`, the law of
    ``gyrover run stand --controller lqr --robot full``) as a policy of
    ``gyrover/Stand-v0``: ``(tau_d, tau_t) = -K dx`` on the deviations of
    :data:`gyrover.full.robot.LQR_STATES` (``beta - pi/2``, ``gamma - gamma_ref``,
    ``theta``, ``beta_a - beta_a0``, the rates) read from the observation (obs="state").

    Computed term by term in the order of the on-board kernel
    (:func:`gyrover.full.robot.onboard_lqr`), so the env under this policy gives the bits
    of that rollout (tests/test_gym_stand.py).

    Parameters
    ----------
    params : FullParams, optional
        The robot (default ``FullParams()``; give the env's if its model keys differ).
    gains : StandGains, optional
        LQR weights (default ``StandGains()``).
    gamma_ref : float
        The rolling angle to hold [rad] (the scenario's ``gamma0``, default 0).
    """

    def __init__(self, params=None, gains=None, gamma_ref: float = 0.0) -> None:
        from ..full.control import lqr_gain
        from ..full.params import FullParams
        from ..full.robot import LQR_STATES

        fp = params or FullParams()
        self.K = lqr_gain(fp, gains)
        self.idx = [STAND_OBS_NAMES.index(n) for n in LQR_STATES]
        ref = {"beta": 0.5 * math.pi, "gamma": float(gamma_ref), "beta_a": fp.beta_a0}
        self.x_ref = [ref.get(n) for n in LQR_STATES]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        o = np.atleast_2d(np.asarray(obs, dtype=float))
        td = 0.0 * o[:, 0]
        tt = 0.0 * o[:, 0]
        for j, (i, r) in enumerate(zip(self.idx, self.x_ref, strict=True)):
            x = o[:, i] if r is None else o[:, i] - r
            td = td - self.K[0, j] * x
            tt = tt - self.K[1, j] * x
        return np.stack([td, tt], axis=-1)
