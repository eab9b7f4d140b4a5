"""Realism settings: one flat, validated key per hardware number, and the two presets.

Every key is prefixed by its piece (``enc_``, ``gyro_``, ``tilt_``, ``accel_``,
``camera_``, ``est_``, ``act_``, ``friction``, ``push``, ``slope``). Each piece has an
on/off switch; a switched-off piece is ideal (a sensor reads the exact value at every
control sample, no friction, instant and unlimited actuators, no push). The numbers are
the same in both presets; only the switches (and ``friction_comp``) differ:

* ``Realism.preset("ideal")`` (also ``Realism()``): every switch off, exact state;
  bit for bit the behaviour of :func:`gyrover.sim.ideal_robot`.
* ``Realism.preset("paper")``: every sensor, the estimator, the actuators, friction
  and its compensation on, with the defaults chosen for Sec. 7 (docs/hardware.md).
  Disturbances (push, slope) stay off: Sec. 7 has none.

``from_values(name, overrides)`` starts from a preset and applies keys, so
``realism=ideal`` with ``friction=1`` is the ideal robot plus the paper's friction.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ..params import Params
from .layout import CAM_BUF, HP_NAMES, N_HP, TRACKER3_MAX_WDT

__all__ = ["Realism", "realism_keys", "hp_vector", "PRESETS", "SWITCHES"]

PRESETS: tuple[str, ...] = ("ideal", "paper")
#: the on/off keys (all False under "ideal", all True under "paper" except the
#: disturbances and friction_lean)
SWITCHES: tuple[str, ...] = (
    "estimator", "enc", "gyro", "tilt", "accel", "camera", "actuators", "friction",
    "friction_lean", "push",
)
_PAPER_ON = ("estimator", "enc", "gyro", "tilt", "accel", "camera", "actuators", "friction")


def check_tracker_sampling(name: str, bandwidth: float, period: float) -> None:
    """Raise ``ValueError`` when a third-order tracker of ``bandwidth`` [rad/s] (the key
    ``name``) sampled every ``period`` [s] diverges (``bandwidth * period >=``
    :data:`TRACKER3_MAX_WDT`): its estimate would grow without bound and the robot fall."""
    if period > 0 and bandwidth * period >= TRACKER3_MAX_WDT:
        raise ValueError(
            f"{name} * control_period = {bandwidth:g} * {period:g} = {bandwidth * period:.3g}: "
            f"the tracker is unstable from {TRACKER3_MAX_WDT} on (at this control_period "
            f"{name} must be < {TRACKER3_MAX_WDT / period:.4g} rad/s)")


def _f(default, desc, **kw):
    return Field(default, description=desc, allow_inf_nan=False, **kw)


class Realism(BaseModel):
    """Hardware realism of the simulated robot (every key documented in docs/hardware.md).

    Units: SI, angles in rad, rates in rad/s, sensor rates in Hz.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    # ---------------------------------------------------------------- estimator
    estimator: bool = Field(False, description="controller gets the estimate from the sensors "
                            "(off: the exact state)")
    est_tilt_crossover: float = _f(1.0, "complementary-filter crossover of tilt sensor and "
                                   "roll gyro [rad/s]", gt=0)
    est_enc_bandwidth: float = _f(100.0, "bandwidth of the encoder rate observer [rad/s]", gt=0)
    est_camera_gain: float = _f(0.3, "fraction of each camera innovation applied", gt=0, le=1)
    # ----------------------------------------------------------------- encoders
    enc: bool = Field(False, description="wheel encoder quantization (off: exact gamma)")
    enc_wheel_cpr: int = Field(4000, gt=0, description="wheel encoder counts per wheel rev")
    enc_fly_cpr: int = Field(1000, gt=0, description="flywheel encoder counts per rev (the "
                             "full robot's; unused on the disk)")
    enc_fly_spin: float = _f(300.0, "flywheel spin rate the flywheel encoder sees [rad/s] "
                             "(the model has no flywheel)", ge=0)
    # -------------------------------------------------------------------- gyros
    gyro: bool = Field(False, description="gyro imperfections (off: exact body rates)")
    gyro_noise: float = _f(0.005, "noise std of each gyro reading [rad/s]", ge=0)
    gyro_bias_yaw: float = _f(0.002, "yaw-gyro bias [rad/s]")
    gyro_bias_roll: float = _f(0.002, "roll-gyro bias [rad/s]")
    gyro_bias_pitch: float = _f(0.002, "pitch-axis bias [rad/s]")
    gyro_resolution: float = _f(0.0025, "gyro quantization step [rad/s]", ge=0)
    gyro_rate: float = _f(1000.0, "gyro sample rate [Hz] (0: every control sample)", ge=0)
    # -------------------------------------------------------------- tilt sensor
    tilt: bool = Field(False, description="tilt-sensor imperfections (off: exact lean)")
    tilt_noise: float = _f(0.002, "noise std of each lean reading [rad]", ge=0)
    tilt_bias: float = _f(0.005, "lean bias (mounting/calibration) [rad]")
    tilt_resolution: float = _f(0.0005, "lean quantization step [rad]", ge=0)
    tilt_rate: float = _f(100.0, "tilt-sensor sample rate [Hz] (0: every control sample)", ge=0)
    # ------------------------------------------------------------ accelerometer
    accel: bool = Field(False, description="accelerometer imperfections (reading unused)")
    accel_noise: float = _f(0.05, "noise std of each reading [m/s^2]", ge=0)
    accel_bias: float = _f(0.05, "bias [m/s^2]")
    accel_resolution: float = _f(0.01, "quantization step [m/s^2]", ge=0)
    # ------------------------------------------------------------------- camera
    camera: bool = Field(False, description="camera position fixes (off: exact position "
                         "at every sample)")
    camera_rate: float = _f(25.0, "frame rate [Hz] (0: no frames, dead reckoning only)", ge=0)
    camera_latency: float = _f(0.06, "exposure-to-robot delay [s]", ge=0)
    camera_fov_x: float = _f(8.0, "ground extent of the image along x [m]", gt=0)
    camera_fov_y: float = _f(6.0, "ground extent of the image along y [m]", gt=0)
    camera_px_x: int = Field(768, gt=0, description="pixels along x (768 H, Sec. 7.2)")
    camera_px_y: int = Field(576, gt=0, description="pixels along y (576 V, Sec. 7.2)")
    camera_x0: float = _f(-2.0, "ground x of the image's first column edge [m]")
    camera_y0: float = _f(-1.0, "ground y of the image's first row edge [m]")
    camera_noise: float = _f(1.0, "centroid noise std [px]", ge=0)
    # ---------------------------------------------------------------- actuators
    actuators: bool = Field(False, description="actuator limits and dynamics (off: instant, "
                            "unlimited)")
    act_steer_torque_max: float = _f(3.0, "steering torque limit |u1| [N m]", gt=0)
    act_drive_torque_max: float = _f(3.0, "drive torque limit |u2| [N m]", gt=0)
    act_torque_lag: float = _f(0.005, "motor torque time constant [s] (0: none)", ge=0)
    act_steer_bandwidth: float = _f(30.0, "steering rate-loop bandwidth [rad/s]", gt=0)
    act_drive_bandwidth: float = _f(30.0, "drive rate-loop bandwidth [rad/s]", gt=0)
    act_steer_rate_max: float = _f(4.0, "steering-rate command limit [rad/s]", gt=0)
    act_drive_rate_max: float = _f(20.0, "wheel-rate command limit [rad/s]", gt=0)
    # ----------------------------------------------------------------- friction
    friction: bool = Field(False, description="joint friction eq. (29) in the plant")
    friction_lean: bool = Field(False, description="also apply the beta entries of eq. (29) "
                                "(beta is not a joint)")
    friction_mu_v_alpha: float = _f(0.17, "viscous coefficient, alpha [N m s/rad]", ge=0)
    friction_mu_v_beta: float = _f(0.15, "viscous coefficient, beta [N m s/rad]", ge=0)
    friction_mu_v_gamma: float = _f(0.09, "viscous coefficient, gamma [N m s/rad]", ge=0)
    friction_mu_d_alpha: float = _f(0.1, "dynamic (Coulomb) coefficient, alpha [N m]", ge=0)
    friction_mu_d_beta: float = _f(0.1, "dynamic (Coulomb) coefficient, beta [N m]", ge=0)
    friction_mu_d_gamma: float = _f(0.07, "dynamic (Coulomb) coefficient, gamma [N m]", ge=0)
    friction_mu_s_alpha: float = _f(0.3, "static coefficient, alpha [N m]", ge=0)
    friction_mu_s_beta: float = _f(0.25, "static coefficient, beta [N m]", ge=0)
    friction_mu_s_gamma: float = _f(0.1, "static coefficient, gamma [N m]", ge=0)
    friction_D: float = _f(0.1, "Stribeck velocity D of Gamma = exp(-|qd|/D) [rad/s]", gt=0)
    friction_eps: float = _f(0.01, "smoothing width of sgn: qd/sqrt(qd^2+eps^2) [rad/s]", gt=0)
    friction_comp: float = _f(0.0, "friction compensation gain in the controller (0 off, "
                              "1 the eq. (29) model; acts only with friction on)", ge=0, le=2)
    # ------------------------------------------------------------- disturbances
    push: bool = Field(False, description="apply the lateral push")
    push_time: float = _f(2.0, "time of the push [s]", ge=0)
    push_dbeta_dot: float = _f(0.3, "beta_dot change of the push [rad/s]")
    push_dalpha_dot: float = _f(0.0, "alpha_dot change of the push [rad/s]")
    slope: float = _f(0.0, "ground slope [rad] (0: flat)", ge=-0.3, le=0.3)
    slope_dir: float = _f(0.0, "azimuth of the uphill direction [rad]")

    @model_validator(mode="after")
    def _consistent(self) -> Realism:
        if self.camera_latency * self.camera_rate > CAM_BUF - 2:
            raise ValueError(
                f"camera_latency * camera_rate = {self.camera_latency * self.camera_rate:g} "
                f"frames in flight; at most {CAM_BUF - 2} are buffered")
        return self

    # ------------------------------------------------------------------ presets
    @classmethod
    def preset(cls, name: str) -> Realism:
        """``"ideal"`` (every piece off) or ``"paper"`` (Sec. 7 hardware, docs/hardware.md)."""
        if name == "ideal":
            return cls()
        if name == "paper":
            return cls(**{k: True for k in _PAPER_ON}, friction_comp=1.0)
        raise ValueError(f"unknown realism {name!r} (choose from {', '.join(PRESETS)})")

    @classmethod
    def from_values(cls, name: str, overrides: dict | None = None) -> Realism:
        """The preset ``name`` with ``overrides`` (key -> value; strings are parsed).

        Pass only the keys the user set. Raises ``ValueError`` with a one-line message.
        """
        base = cls.preset(name)
        overrides = dict(overrides or {})
        unknown = sorted(set(overrides) - set(cls.model_fields))
        if unknown:
            raise ValueError(f"unknown realism key {unknown[0]!r}")
        try:
            return cls(**{**base.model_dump(), **overrides})
        except ValidationError as e:
            err = e.errors()[0]
            loc = ".".join(str(p) for p in err.get("loc", ())) or "realism"
            msg = err.get("msg", str(e)).removeprefix("Value error, ")
            raise ValueError(f"{loc}: {msg}") from None

    def label(self) -> str:
        """``"ideal"`` or ``"paper"`` when equal to that preset, else ``"custom"``."""
        for n in PRESETS:
            if self == Realism.preset(n):
                return n
        return "custom"

    def changed(self, name: str = "ideal") -> dict:
        """The keys whose value differs from preset ``name``."""
        ref = Realism.preset(name).model_dump()
        return {k: v for k, v in self.model_dump().items() if ref[k] != v}


def realism_keys() -> dict[str, object]:
    """Every realism key with its default (the ``"ideal"`` preset's value)."""
    return Realism().model_dump()


def hp_vector(realism: Realism, params: Params | None = None) -> np.ndarray:
    """The hardware parameter vector ``hp`` (layout :data:`.layout.HP_NAMES`).

    ``params`` is the nominal model (default :class:`gyrover.Params`): its R is the
    estimator's wheel radius, its inertias set the inner-loop gains. Switched-off pieces
    are laid out so that the kernels reduce exactly to the ideal plant: infinite limits,
    zero lag; the friction compensation is zero unless friction is on (it compensates the
    robot's friction; scale it with ``friction_comp`` to study a mismatch).
    """
    p = params or Params()
    r = realism
    act = r.actuators
    inf = math.inf
    J_a = p.Ix  # steering: alpha inertia at the upright (M11 = Ix at beta = pi/2)
    J_g = p.Iz + p.m * p.R**2  # drive: M33
    wa, wg = r.act_steer_bandwidth, r.act_drive_bandwidth
    wc, we = r.est_tilt_crossover, r.est_enc_bandwidth
    v = {
        "est": r.estimator, "enc": r.enc, "gyro": r.gyro, "tilt": r.tilt, "camera": r.camera,
        "friction": r.friction, "friction_lean": r.friction_lean, "push": r.push,
        "R": p.R,
        "enc_cpr": r.enc_wheel_cpr,
        "gyro_noise": r.gyro_noise, "gyro_bias_yaw": r.gyro_bias_yaw,
        "gyro_bias_roll": r.gyro_bias_roll, "gyro_bias_pitch": r.gyro_bias_pitch,
        "gyro_res": r.gyro_resolution, "gyro_rate": r.gyro_rate,
        "tilt_noise": r.tilt_noise, "tilt_bias": r.tilt_bias, "tilt_res": r.tilt_resolution,
        "tilt_rate": r.tilt_rate,
        "cam_rate": r.camera_rate, "cam_lat": r.camera_latency, "cam_x0": r.camera_x0,
        "cam_y0": r.camera_y0, "cam_px": r.camera_fov_x / r.camera_px_x,
        "cam_py": r.camera_fov_y / r.camera_px_y, "cam_nx": r.camera_px_x,
        "cam_ny": r.camera_px_y, "cam_noise": r.camera_noise,
        "est_kp": 2.0 * wc, "est_ki": wc * wc,
        "est_l1": 3.0 * we, "est_l2": 3.0 * we * we, "est_l3": we**3,
        "est_camk": r.est_camera_gain,
        "tmax_a": r.act_steer_torque_max if act else inf,
        "tmax_g": r.act_drive_torque_max if act else inf,
        "lag": r.act_torque_lag if act else 0.0,
        "kp_a": J_a * wa, "ki_a": J_a * wa * wa / 4.0,
        "kp_g": J_g * wg, "ki_g": J_g * wg * wg / 4.0,
        "rmax_a": r.act_steer_rate_max if act else inf,
        "rmax_g": r.act_drive_rate_max if act else inf,
        "muv_a": r.friction_mu_v_alpha, "muv_b": r.friction_mu_v_beta,
        "muv_g": r.friction_mu_v_gamma,
        "mud_a": r.friction_mu_d_alpha, "mud_b": r.friction_mu_d_beta,
        "mud_g": r.friction_mu_d_gamma,
        "mus_a": r.friction_mu_s_alpha, "mus_b": r.friction_mu_s_beta,
        "mus_g": r.friction_mu_s_gamma,
        "fric_D": r.friction_D, "fric_eps": r.friction_eps,
        "comp": r.friction_comp if r.friction else 0.0,  # compensates the robot's friction
        "push_t": r.push_time, "push_dbd": r.push_dbeta_dot, "push_dad": r.push_dalpha_dot,
        "slope": r.slope, "slope_dir": r.slope_dir,
    }
    assert set(v) == set(HP_NAMES), set(v) ^ set(HP_NAMES)
    out = np.array([float(v[n]) for n in HP_NAMES], dtype=float)
    assert out.shape == (N_HP,)
    return out
