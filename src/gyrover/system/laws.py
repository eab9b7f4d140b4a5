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
from ..control.position import lean_steering_k, steady_lean_k
from ..elementary import sat_k
from ..layout import field_index
from ..model import SAD, SB, SBD, SGD, SX, UA, UG
from ..params import P_R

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


GM = field_index(ManualGains)
GM_ALPHA_DOT_MAX, GM_GAMMA_DOT_MAX = GM["alpha_dot_max"], GM["gamma_dot_max"]
GM_LEAN_BANDWIDTH, GM_LEAN_DAMPING, GM_GD_FLOOR = (
    GM["lean_bandwidth"], GM["lean_damping"], GM["gd_floor"])
GM_SPEED_MAX, GM_TURN_RATE_MAX = GM["speed_max"], GM["turn_rate_max"]
GM_K_TURN, GM_TURN_LEAN_MAX = GM["k_turn"], GM["turn_lean_max"]
GS = field_index(SafeStopGains)
GS_ALPHA_DOT_MAX, GS_GAMMA_DOT_MAX = GS["alpha_dot_max"], GS["gamma_dot_max"]
GS_LEAN_BANDWIDTH, GS_LEAN_DAMPING, GS_GD_FLOOR = (
    GS["lean_bandwidth"], GS["lean_damping"], GS["gd_floor"])
GS_LEAN_RATE, GS_LEAN_FINAL = GS["lean_rate"], GS["lean_final"]
#: References: manual ``[speed, turn_rate]``, safe-stop ``[t_start]``.
RF_SPEED, RF_TURN_RATE = 0, 1
RF_T_START = 0
#: Memory: manual ``[direction, lean correction (turning-rate integral), last sample time
#: (-1 before the first)]``; safe-stop ``[direction, side it lies down to]``.
CM_DIR, CM_TURN_LEAN, CM_T_PREV = 0, 1, 2
CS_DIR, CS_SIDE = 0, 1


@kernel
def _manual_init(s, pc, g, ref, cs):
    cs[CM_DIR] = where(s[SGD] < 0.0, -1.0, 1.0)
    cs[CM_TURN_LEAN] = 0.0 * s[SX]
    cs[CM_T_PREV] = -1.0 + 0.0 * s[SX]


@kernel
def _manual_law(t, s, pc, g, ref, cs, u):
    v = sat_k(ref[RF_SPEED], g[GM_SPEED_MAX])
    w = sat_k(ref[RF_TURN_RATE], g[GM_TURN_RATE_MAX])
    sg = where(v > 0.0, 1.0, where(v < 0.0, -1.0, cs[CM_DIR]))
    cs[CM_DIR] = sg
    ug = sat_k(sg * np.maximum(np.abs(v) / pc[P_R], g[GM_GD_FLOOR]), g[GM_GAMMA_DOT_MAX])
    # the steady-turn lean alone turns at the wrong rate when the lean estimate is biased
    # (a tilt-sensor bias of 5 mrad: -0.36 rad/s at 0.4 m/s): integral action on the
    # measured turning rate corrects the lean reference
    dt = where(cs[CM_T_PREV] < 0.0, 0.0, t - cs[CM_T_PREV])
    cs[CM_T_PREV] = t + 0.0 * cs[CM_T_PREV]
    cs[CM_TURN_LEAN] = sat_k(cs[CM_TURN_LEAN] + dt * g[GM_K_TURN] * (w - s[SAD]),
                             g[GM_TURN_LEAN_MAX])
    lean_ref = steady_lean_k(pc, w, ug) + sg * cs[CM_TURN_LEAN]
    u[UA] = lean_steering_k(pc, s[SB], s[SBD], ug, lean_ref, g[GM_LEAN_BANDWIDTH],
                            g[GM_LEAN_DAMPING], g[GM_ALPHA_DOT_MAX])
    u[UG] = ug


@kernel
def _safe_stop_init(s, pc, g, ref, cs):
    cs[CS_DIR] = where(s[SGD] < 0.0, -1.0, 1.0)
    cs[CS_SIDE] = where(s[SB] < 0.5 * np.pi, -1.0, 1.0)  # lie down on the side it leans to


@kernel
def _safe_stop_law(t, s, pc, g, ref, cs, u):
    ug = sat_k(cs[CS_DIR] * g[GS_GD_FLOOR], g[GS_GAMMA_DOT_MAX])
    lean = cs[CS_SIDE] * np.minimum(g[GS_LEAN_RATE] * np.maximum(t - ref[RF_T_START], 0.0),
                                    g[GS_LEAN_FINAL])
    u[UA] = lean_steering_k(pc, s[SB], s[SBD], ug, lean, g[GS_LEAN_BANDWIDTH],
                            g[GS_LEAN_DAMPING], g[GS_ALPHA_DOT_MAX])
    u[UG] = ug


MANUAL = Controller("manual", "joystick", "velocity", ManualGains, _manual_law, _manual_init,
                    n_memory=3, describe="manual drive: speed and turning rate (Sec. 7)",
                    extra={"stateful": True})
SAFE_STOP = Controller("safe_stop", "ramp", "velocity", SafeStopGains, _safe_stop_law,
                       _safe_stop_init, n_memory=2,
                       describe="safe-stop: slow lean onto the side, then motors off",
                       extra={"stateful": True})
