"""Build a :class:`gyrover.sim.Robot` from :class:`Realism` settings, and inspect it."""

from __future__ import annotations

import numpy as np

from .._rng import seed_for
from ..model import N_STATE, SAD, SGD, UA, UG
from ..params import Params
from ..robot import Robot
from . import kernels as K
from .layout import (
    CH_ACCEL,
    CH_GYRO_PITCH,
    CH_GYRO_ROLL,
    CH_GYRO_YAW,
    CH_TILT,
    CH_TILT_PITCH,
    N_EM,
)
from .settings import Realism, hp_vector

__all__ = ["build_robot", "replay_estimates", "read_sensors"]


def build_robot(kind: str, realism: Realism | None = None, params: Params | None = None) -> Robot:
    """The simulated hardware for a controller of ``kind`` under ``realism``.

    Parameters
    ----------
    kind : {"torque", "velocity"}
        ``"torque"``: the law gives torques (u1, u2) of eq. (1) (balance law);
        ``"velocity"``: the law gives rate commands (u_alpha, u_gamma) of eq. (18).
    realism : Realism
        The settings (default: the ``"ideal"`` preset).
    params : Params, optional
        Nominal model (default ``Params()``): the estimator's wheel radius and the
        inertias that tune the inner rate loops. The *plant* always uses the
        ``plant_params`` of the simulation.

    Returns
    -------
    Robot
        Kernels and ``hp`` (:func:`gyrover.hardware.settings.hp_vector`). The full state
        is the 8 mechanical components (:data:`gyrover.model.STATE_NAMES`) followed by
        the actuator states: torque kind, n_state = 10 (motor torques s[8], s[9]);
        velocity kind with actuators, 12 (plus the PI integrals s[10], s[11]); velocity
        kind without actuators (eq. 18), 8. ``hp`` rows may be varied per run within one
        batch (any numbers); the kernel set (which depends on ``kind`` and, for the
        velocity kind, on ``actuators``) may not.
    """
    realism = realism if realism is not None else Realism()
    hp = hp_vector(realism, params)
    name = realism.label()
    if kind == "torque":
        return Robot(name, "torque", K.deriv_torque, on_sample=K.on_sample_torque,
                     observe=K.observe, disturb=K.disturb, hp=hp, n_state=10, n_em=N_EM,
                     continuous_ok=False, lanes=True)
    if kind == "velocity":
        if realism.actuators:
            return Robot(name, "velocity", K.deriv_velocity_pi,
                         on_sample=K.on_sample_velocity_pi, observe=K.observe,
                         disturb=K.disturb, hp=hp, n_state=12, n_em=N_EM, continuous_ok=False,
                         lanes=True)
        return Robot(name, "velocity", K.deriv_velocity_instant,
                     on_sample=K.on_sample_velocity_instant, observe=K.observe,
                     disturb=K.disturb, hp=hp, n_state=8, n_em=N_EM, continuous_ok=False,
                     lanes=True)
    raise ValueError(f"unknown plant kind {kind!r} (torque or velocity)")


def replay_estimates(robot: Robot, trajectory: np.ndarray, seed: int | np.uint64 = 0,
                     *, hp: np.ndarray | None = None, s0: np.ndarray | None = None,
                     raw_seed: bool = False) -> np.ndarray:
    """The estimates the controller saw, recomputed from a recorded run.

    ``trajectory`` holds the rows of a run recorded at *every* control sample
    (``record_period = control_period``), columns :data:`gyrover.sim.COLUMNS` (a
    :class:`gyrover.sim.Result` ``.data``). ``observe`` depends only on the sample time,
    index, true state, ``hp`` and the seed, so this is exactly the estimate of the run
    (``seed`` as given to :func:`gyrover.sim.simulate`; ``raw_seed=True`` when it is the
    per-run uint64 seed of a batch). Rows are taken after ``on_sample``; for the eq. (18)
    robot (velocity, no actuators) the rate slots are restored to what observe saw (the
    previous command, or ``s0`` at k = 0). Returns an array (T, 8).
    """
    data = np.asarray(trajectory, dtype=float)
    t = data[:, 0]
    S = data[:, 1:1 + N_STATE].copy()
    if robot.on_sample is K.on_sample_velocity_instant:
        first = S[0].copy() if s0 is None else np.asarray(s0, dtype=float)
        S[1:, SAD] = data[:-1, 1 + N_STATE + UA]  # trajectory columns: t, s, u
        S[1:, SGD] = data[:-1, 1 + N_STATE + UG]
        S[0, SAD], S[0, SGD] = first[SAD], first[SGD]
    hp = robot.hp if hp is None else np.asarray(hp, dtype=float)
    sd = np.asarray([seed], dtype=np.uint64) if raw_seed else seed_for(int(seed), 0)[None]
    em = np.zeros((robot.n_em, 1))
    sh = np.zeros((8, 1))
    out = np.empty((len(t), 8))
    with np.errstate(all="ignore"):
        for k in range(len(t)):
            robot.observe(float(t[k]), k, S[k][:, None], hp[:, None], sd, em, sh)
            out[k] = sh[:, 0]
    return out


def read_sensors(realism: Realism, s: np.ndarray, *, k: int = 0, seed: int = 0,
                 params: Params | None = None, control_period: float = 1e-3
                 ) -> dict[str, np.ndarray]:
    """Every sensor's raw reading at sample ``k`` for true states ``s`` (..., 8).

    For inspection and tests; includes the sensors the estimator does not use (the
    flywheel encoder, the accelerometer, the tilt sensor's pitch axis). Readings are
    those of a fresh sample (no hold); a switched-off sensor reads the exact value.
    Keys: ``gyro_yaw gyro_roll gyro_pitch tilt_lean tilt_pitch enc_wheel enc_fly_rate
    accel_lateral camera_x camera_y camera_in_view``.
    """
    with np.errstate(over="ignore"):  # the uint64 hash wraps by design
        return _read(realism, s, k, seed, params or Params(), control_period)


def _read(r: Realism, s, k: int, seed: int, p: Params, control_period: float) -> dict:
    hp = hp_vector(r, p)
    S = np.moveaxis(np.asarray(s, dtype=float), -1, 0)
    shape = S.shape[1:]
    H = hp.reshape(hp.shape + (1,) * len(shape))
    sd = np.broadcast_to(seed_for(seed, 0), shape).astype(np.uint64)
    wz, wx, wy = K.gyro_true_k(S)
    g = r.gyro
    nz, res = r.gyro_noise, r.gyro_resolution

    def gyro(true, bias, ch):
        return K.gyro_reading_k(true, bias, nz, res, sd, k, ch) if g else true

    lean = K.tilt_true_k(S, r.slope, r.slope_dir)
    tilt = (K.tilt_reading_k(lean, r.tilt_bias, r.tilt_noise, r.tilt_resolution, sd, k, CH_TILT)
            if r.tilt else lean)
    # the model has no pitch degree of freedom of the body: the pitch axis reads 0
    pitch = (K.tilt_reading_k(0.0 * lean, r.tilt_bias, r.tilt_noise, r.tilt_resolution, sd, k,
                              CH_TILT_PITCH) if r.tilt else 0.0 * lean)
    enc = K.encoder_reading_k(S[4], float(r.enc_wheel_cpr)) if r.enc else S[4]
    # flywheel: constant spin; rate = counts in one control period / period
    q_fly = 2.0 * np.pi / r.enc_fly_cpr / control_period
    fly = (np.floor(r.enc_fly_spin / q_fly) * q_fly if r.enc else r.enc_fly_spin) + 0.0 * S[0]
    acc_t = K.accelerometer_true_k(p.as_array().reshape((5,) + (1,) * len(shape)), S,
                                   r.slope, r.slope_dir)
    acc = (K.quantize_k(acc_t + r.accel_bias + r.accel_noise * K.noise_k(sd, k, CH_ACCEL),
                        r.accel_resolution) if r.accel else acc_t)
    cb = np.cos(S[3])
    X = S[0] + p.R * np.sin(S[2]) * cb
    Y = S[1] - p.R * np.cos(S[2]) * cb
    if r.camera:
        cx, cy, inside = K.camera_reading_k(X, Y, H, sd, k)
    else:
        cx, cy, inside = X, Y, np.ones(shape, dtype=bool)
    return {
        "gyro_yaw": gyro(wz, r.gyro_bias_yaw, CH_GYRO_YAW),
        "gyro_roll": gyro(wx, r.gyro_bias_roll, CH_GYRO_ROLL),
        "gyro_pitch": gyro(wy, r.gyro_bias_pitch, CH_GYRO_PITCH),
        "tilt_lean": tilt, "tilt_pitch": pitch, "enc_wheel": enc, "enc_fly_rate": fly,
        "accel_lateral": acc, "camera_x": cx, "camera_y": cy, "camera_in_view": inside,
    }
