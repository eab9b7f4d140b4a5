"""The two laws the live system adds: manual drive and safe-stop (rate commands, eq. 18).

Both are kernels built from the lean loop of the improved tracking laws
(:func:`gyrover.control.position.lean_steering_k`, :func:`steady_lean_k`): the wheel
rate ``u_gamma`` is commanded and the steering rate ``u_alpha`` makes the lean
``beta - pi/2`` follow a reference. They are :class:`gyrover.control.base.Controller`
objects like the registered laws (not registered: no offline task uses them).

Manual (Sec. 7: two joysticks, speed and tilt; on the disk the second sets the turning
rate). ``ref = [speed (m/s), turn_rate (rad/s)]``: ``u_gamma = speed / R``, held at least
at the floor rate ``gd_floor`` in the last direction of travel (the disk cannot stand
still, docs/system.md); the lean reference is the steady-turn lean of eq. (18) for that
turning rate at that wheel rate (:func:`steady_lean_k`).

Safe-stop. ``ref = [t_start]``: the wheel slows to the floor rate and the lean reference
ramps at ``lean_rate`` to ``lean_final``; the controller then switches the motors off and
the disk settles on its side (an ending, not a fall).
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .._jit import kernel, where
from ..control.base import Controller
from ..control.position import lean_steering_k, sat_k, steady_lean_k

__all__ = ["ManualGains", "SafeStopGains", "MANUAL", "SAFE_STOP"]


def _f(default: float, desc: str, **kw):
    return Field(default, description=desc, allow_inf_nan=False, **kw)


class ManualGains(BaseModel):
    """Gains of the manual-drive law (fields in order form the gain vector)."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    alpha_dot_max: float = _f(3.0, "steering-rate command limit [rad/s]", gt=0)
    gamma_dot_max: float = _f(30.0, "wheel-rate command limit [rad/s]", gt=0)
    lean_bandwidth: float = _f(4.0, "lean loop natural frequency [rad/s]", gt=0)
    lean_damping: float = _f(0.9, "lean loop damping ratio", gt=0)
    gd_floor: float = _f(1.5, "least wheel rate: the disk keeps rolling [rad/s]", gt=0)
    speed_max: float = _f(1.5, "largest speed command [m/s]", gt=0)
    turn_rate_max: float = _f(1.0, "largest turning-rate command [rad/s]", gt=0)
    k_turn: float = _f(0.03, "integral gain from turning-rate error to lean [rad/rad]", ge=0)
    turn_lean_max: float = _f(0.1, "limit of the integral's lean correction [rad]", ge=0)


class SafeStopGains(BaseModel):
    """Gains of the safe-stop law."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    alpha_dot_max: float = _f(3.0, "steering-rate command limit [rad/s]", gt=0)
    gamma_dot_max: float = _f(30.0, "wheel-rate command limit [rad/s]", gt=0)
    lean_bandwidth: float = _f(4.0, "lean loop natural frequency [rad/s]", gt=0)
    lean_damping: float = _f(0.9, "lean loop damping ratio", gt=0)
    gd_floor: float = _f(1.5, "wheel rate while it lies down [rad/s]", gt=0)
    lean_rate: float = _f(0.15, "rate of the lean reference ramp [rad/s]", gt=0)
    lean_final: float = _f(1.0, "lean |beta - pi/2| at which the motors go off [rad]", gt=0,
                           lt=1.5)


@kernel
def _manual_init(s, pc, g, ref, cs):
    cs[0] = where(s[7] < 0.0, -1.0, 1.0)
    cs[1] = 0.0 * s[0]
    cs[2] = -1.0 + 0.0 * s[0]


@kernel
def _manual_law(t, s, pc, g, ref, cs, u):
    v = sat_k(ref[0], g[5])
    w = sat_k(ref[1], g[6])
    sg = where(v > 0.0, 1.0, where(v < 0.0, -1.0, cs[0]))
    cs[0] = sg
    ug = sat_k(sg * np.maximum(np.abs(v) / pc[1], g[4]), g[1])
    # the steady-turn lean alone turns at the wrong rate when the lean estimate is biased
    # (a tilt-sensor bias of 5 mrad: -0.36 rad/s at 0.4 m/s): integral action on the
    # measured turning rate corrects the lean reference
    dt = where(cs[2] < 0.0, 0.0, t - cs[2])
    cs[2] = t + 0.0 * cs[2]
    cs[1] = sat_k(cs[1] + dt * g[7] * (w - s[5]), g[8])
    lean_ref = steady_lean_k(pc, w, ug) + sg * cs[1]
    u[0] = lean_steering_k(pc, s[3], s[6], ug, lean_ref, g[2], g[3], g[0])
    u[1] = ug


@kernel
def _safe_stop_init(s, pc, g, ref, cs):
    cs[0] = where(s[7] < 0.0, -1.0, 1.0)
    cs[1] = where(s[3] < 0.5 * np.pi, -1.0, 1.0)  # lie down on the side it leans to


@kernel
def _safe_stop_law(t, s, pc, g, ref, cs, u):
    ug = sat_k(cs[0] * g[4], g[1])
    lean = cs[1] * np.minimum(g[5] * np.maximum(t - ref[0], 0.0), g[6])
    u[0] = lean_steering_k(pc, s[3], s[6], ug, lean, g[2], g[3], g[0])
    u[1] = ug


MANUAL = Controller("manual", "joystick", "velocity", ManualGains, _manual_law, _manual_init,
                    n_memory=3, describe="manual drive: speed and turning rate (Sec. 7)",
                    extra={"stateful": True})
SAFE_STOP = Controller("safe_stop", "ramp", "velocity", SafeStopGains, _safe_stop_law,
                       _safe_stop_init, n_memory=2,
                       describe="safe-stop: slow lean onto the side, then motors off",
                       extra={"stateful": True})
