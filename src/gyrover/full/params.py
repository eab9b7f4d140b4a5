"""Parameters of the full Gyrover: wheel, internal mechanism, tilting flywheel.

The paper publishes no numbers. The defaults are round figures for a robot the size of
the third-generation Gyrover of the authors' other publications (a 34 cm wheel, about
7 kg in all, the total of :class:`gyrover.Params`), split into the three bodies by
simple shapes; each default says where it comes from. They are plausible, not measured.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..params import Params
from .names import PARAM_SYMBOLS

__all__ = ["FullParams"]

_R = 0.17
_M_W = 2.5
_M_I = 3.3
_M_F = 1.2
_R_F = 0.10  # flywheel radius (a solid disk): sets Iz_f, Ix_f


class FullParams(BaseModel):
    """Immutable, validated parameters of the full robot (SI units, radians).

    Parameters
    ----------
    R : float
        Wheel radius [m]: 0.17 (34 cm wheel, as :class:`gyrover.Params`).
    m_w, Ix_w, Iz_w : float
        Wheel (tyre, rim, shell) mass [kg] and inertias about its centre, diametral and
        axial [kg m^2]: 2.5 kg as a thin ring-like shell with ``Iz_w = 0.8 m_w R^2``
        (mass mostly at the rim) and ``Ix_w = Iz_w / 2`` (thin planar body).
    m_i, l_i, Ix_i, Iz_i : float
        Internal mechanism (batteries, motors, electronics, gimbal frame): 3.3 kg, its
        centre ``l_i = 0.05`` m below the axle (the pendulum arm), inertias about its own
        centre ``Ix_i = 0.012`` (transverse), ``Iz_i = 0.015`` (about the axle) [kg m^2]:
        a 0.2 m x 0.1 m x 0.1 m block.
    m_f, l_f, Ix_f, Iz_f : float
        Flywheel: 1.2 kg solid disk of radius 0.10 m, ``Iz_f = m_f r^2 / 2 = 0.006``,
        ``Ix_f = Iz_f / 2``; its centre ``l_f = 0.02`` m below the axle.
    g : float
        Gravity [m/s^2].
    c_yaw : float
        Yaw (pivoting) friction at the contact [N m s/rad]: torque ``-c_yaw * omega_z``
        on the wheel. 0 by default (the paper's ideal contact).
    flywheel_rate : float
        Flywheel spin relative to the gimbal held by the spin motor [rad/s]: 500 (about
        4800 rpm), h = Iz_f * 500 = 3 N m s, about 3.6 times the standstill threshold
        ``sqrt(m g R A')`` of these figures (see ``docs/full-robot.md``).
    tilt_locked : bool
        True: the tilt joint is rigid at ``beta_a0`` (gimbal locked).
    beta_a0 : float
        Initial flywheel tilt [rad].
    tilt_max, tilt_rate_max : float
        Tilt range ``|beta_a| <= tilt_max`` [rad] (1.2, a mechanical stop) and tilt rate
        limit [rad/s] (6): a geared servo.
    mu : float
        Contact friction coefficient (0.8, rubber on a hard floor).
    drive_torque_max, tilt_torque_max, spin_torque_max : float
        Motor torque limits [N m]: drive 2.0 (it reacts on the pendulum anyway:
        sustained drive is bounded by ``(m_i l_i + m_f l_f) g`` = 1.85 N m); tilt 5.0
        (holding the gimbal against the gyroscopic torque ``h * alpha_dot`` takes 3 N m
        at h = 3 N m s and 1 rad/s of yaw); spin 0.5.
    spin_gain : float
        Proportional gain of the flywheel speed servo [N m s/rad].
    k_tilt : float
        Gain of the tilt-rate servo that realises a tilt-rate command [N m s/rad].
    k_center : float
        Pull of the tilt-rate command back to beta_a = 0 in the steering loop [1/s].
    k_yaw, k_wheel : float
        Rate loops realising the velocity commands of eq. (18) on the full robot: yaw
        torque ``k_yaw (alpha_dot* - alpha_dot)`` [N m s/rad], drive torque ``k_wheel
        (gamma_dot* - gamma_dot)`` [N m s/rad].
    yaw_rate_max, yaw_accel_max, wheel_accel_max : float
        Limits of the references of the balance-and-steer loop (inner loops ``track`` and
        ``model``): |alpha_dot*| <= 0.5 rad/s: a steady yaw alpha_dot costs a tilt torque
        ``h alpha_dot`` (1.5 N m of the motor's 5 at 0.5 rad/s) and a lean of about 0.31
        rad per rad/s at standstill, 0.44 at 6 rad/s of wheel rate (``python -m
        gyrover.full.compare --numbers``); slews of 10 rad/s^2 (yaw: the size of the
        reference step the loop's LQR sees; at 1 rad/s^2 the heading lags the laws'
        commands: ``python -m gyrover.full.compare --sweep``, docs/full-robot.md) and
        3 rad/s^2 (wheel; the drive's sustained torque over the rolling inertia is about
        7 rad/s^2).
    curvature_hold, yaw_tilt_share : float
        Reference shaping of the model-following loop (``inner_loop = model``, velocity
        laws): where the yaw reference falls short of the law's yaw-rate command, the
        wheel-rate reference is cut so that the contact path keeps the commanded
        curvature (1: fully, 0: not at all, today's loop before issue 11's robustness
        work); and the yaw reference stays within ``yaw_tilt_share tilt_torque_max / h``
        (0.6: 1 rad/s at h = 3 N m s), the steady tilt torque ``h alpha_dot`` leaving the
        rest of the motor to the loop's transients (``python -m gyrover.full.compare
        --reach``, docs/full-robot.md).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    R: float = Field(_R, gt=0, description="wheel radius [m]")
    m_w: float = Field(_M_W, gt=0, description="wheel mass [kg]")
    Ix_w: float = Field(0.4 * _M_W * _R**2, gt=0, description="wheel diametral inertia [kg m^2]")
    Iz_w: float = Field(0.8 * _M_W * _R**2, gt=0, description="wheel axial inertia [kg m^2]")
    m_i: float = Field(_M_I, ge=0, description="mechanism mass [kg]")
    l_i: float = Field(0.05, ge=0, description="mechanism centre below the axle [m]")
    Ix_i: float = Field(0.012, ge=0, description="mechanism transverse inertia [kg m^2]")
    Iz_i: float = Field(0.015, ge=0, description="mechanism axial inertia [kg m^2]")
    m_f: float = Field(_M_F, ge=0, description="flywheel mass [kg]")
    l_f: float = Field(0.02, ge=0, description="flywheel centre below the axle [m]")
    Ix_f: float = Field(0.25 * _M_F * _R_F**2, ge=0, description="flywheel transverse inertia")
    Iz_f: float = Field(0.5 * _M_F * _R_F**2, ge=0, description="flywheel axial inertia [kg m^2]")
    g: float = Field(9.81, gt=0, description="gravity [m/s^2]")
    c_yaw: float = Field(0.0, ge=0, description="yaw friction at the contact [N m s/rad]")
    flywheel_rate: float = Field(500.0, description="flywheel spin rate [rad/s]")
    tilt_locked: bool = Field(False, description="tilt joint rigid")
    beta_a0: float = Field(0.0, description="initial flywheel tilt [rad]")
    tilt_max: float = Field(1.2, gt=0, le=math.pi / 2, description="tilt range [rad]")
    tilt_rate_max: float = Field(6.0, gt=0, description="tilt rate limit [rad/s]")
    mu: float = Field(0.8, gt=0, description="contact friction coefficient")
    drive_torque_max: float = Field(2.0, gt=0, description="drive motor torque limit [N m]")
    tilt_torque_max: float = Field(5.0, gt=0, description="tilt motor torque limit [N m]")
    spin_torque_max: float = Field(0.5, gt=0, description="spin motor torque limit [N m]")
    spin_gain: float = Field(0.05, gt=0, description="flywheel speed servo gain [N m s/rad]")
    k_tilt: float = Field(2.0, gt=0, description="tilt-rate servo gain [N m s/rad]")
    k_center: float = Field(0.5, ge=0, description="tilt centring in the steering loop [1/s]")
    k_yaw: float = Field(1.0, gt=0, description="yaw-rate loop gain [N m s/rad]")
    k_wheel: float = Field(1.0, gt=0, description="wheel-rate loop gain [N m s/rad]")
    yaw_rate_max: float = Field(0.5, gt=0, description="tracking loop: largest yaw rate [rad/s]")
    yaw_accel_max: float = Field(10.0, gt=0, description="tracking loop: yaw slew [rad/s^2]")
    wheel_accel_max: float = Field(3.0, gt=0, description="tracking loop: wheel slew [rad/s^2]")
    curvature_hold: float = Field(1.0, ge=0, le=1, description="model loop: share of the "
                                  "wheel-rate cut that keeps the commanded path curvature")
    yaw_tilt_share: float = Field(0.6, gt=0, le=1, description="model loop: share of the "
                                  "tilt torque a steady yaw h alpha_dot may take")

    @field_validator("*", mode="before")
    @classmethod
    def _number(cls, v: object, info) -> object:  # noqa: ANN001
        if info.field_name == "tilt_locked":
            if not isinstance(v, bool):
                raise ValueError(f"tilt_locked must be true or false, got {v!r}")
            return v
        if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer):
            raise ValueError(f"{info.field_name} must be a number, got {v!r}")
        if not math.isfinite(float(v)):
            raise ValueError(f"{info.field_name} must be finite, got {v!r}")
        return float(v)

    @model_validator(mode="after")
    def _physical(self) -> FullParams:
        for name, ix, iz in (("wheel", self.Ix_w, self.Iz_w), ("mechanism", self.Ix_i, self.Iz_i),
                             ("flywheel", self.Ix_f, self.Iz_f)):
            if iz > 2.0 * ix * (1 + 1e-12):  # axisymmetric: Iz <= Ix + Ix (triangle inequality)
                raise ValueError(f"{name}: axial inertia {iz} exceeds twice the transverse "
                                 f"{ix} (no rigid body has such inertias)")
        for name in ("l_i", "l_f"):
            if getattr(self, name) >= self.R:
                raise ValueError(f"{name} = {getattr(self, name)} must be inside the wheel (< R)")
        if abs(self.beta_a0) > self.tilt_max:
            raise ValueError(f"beta_a0 = {self.beta_a0} is outside the tilt range {self.tilt_max}")
        return self

    # ------------------------------------------------------------------ derived
    @property
    def m(self) -> float:
        """Total mass [kg]."""
        return self.m_w + self.m_i + self.m_f

    @property
    def h(self) -> float:
        """Flywheel axial momentum at its rate, robot at rest: ``Iz_f * flywheel_rate``."""
        return self.Iz_f * self.flywheel_rate

    @property
    def A_prime(self) -> float:
        """Diametral inertia of everything about the wheel centre (theta = beta_a = 0)."""
        return (self.Ix_w + self.Ix_i + self.m_i * self.l_i**2 + self.Ix_f
                + self.m_f * self.l_f**2)

    @property
    def mgl(self) -> float:
        """Gravity moment per radian of lean at the upright: ``g (m R - m_i l_i - m_f l_f)``."""
        return self.g * (self.m * self.R - self.m_i * self.l_i - self.m_f * self.l_f)

    def vector(self) -> np.ndarray:
        """Kernel parameter vector, order :data:`gyrover.full.names.PARAM_SYMBOLS`."""
        return np.array([getattr(self, n) for n in PARAM_SYMBOLS], dtype=float)

    def disk_params(self) -> Params:
        """The paper's disk model closest to this robot (for the disk-model laws):
        total mass, ``Ix = A'`` and ``Iz = Iz_w`` (what rolls with the wheel)."""
        return Params(m=self.m, R=self.R, Ix=self.A_prime, Iz=self.Iz_w, g=self.g)

    def replace(self, **changes: object) -> FullParams:
        """A copy with some fields changed (validated again)."""
        return FullParams(**{**self.model_dump(), **changes})
