"""Balance control, improved (task "balance", name "improved"): robust to noise and mismatch.

Plant: the torque model of eq. (1), like the paper law (:mod:`gyrover.control.balance`).
The law computes accelerations ``u5 = alpha_ddot``, ``u6 = gamma_ddot`` of eq. (6) and
realises them with the computed-torque transform (:func:`gyrover.model.computed_torque_k`)
using the *controller's* model parameters. Notation: ``e = beta - pi/2``, ``ad, bd, gd``
the rates, ``w = ad gd``; eq. (6), corrected::

    e'' = -G_m cos b - I_m cos b sin b ad^2 - J_m sin b w

The lean is steered by the product ``w`` (the centripetal term). Prop. 1 steers it with
``gd`` and divides by ``h3 = -J_m sin b ad``, which it drives to zero: noise and model
error are amplified by ``1/ad`` as the run proceeds. This law steers with ``ad`` and keeps
the wheel rolling at a floor rate, so its authority ``J_m gd`` never vanishes.

Law (all quantities from the estimated state and the controller's model)
------------------------------------------------------------------------
0. *Lean offset* ``b``: an estimate of the offset between the sensed and the true lean
   (tilt-sensor bias), by an observer of the lean rate: ``z`` integrates the model's lean
   acceleration at the corrected lean ``beta - b`` and both follow the prediction error
   (:func:`lean_offset_update_k`, bandwidth ``w_bias``, ``|b| <= bias_max``). The law
   uses ``beta - b`` as the lean. Without it a sensor bias ``b`` leaves the robot leaning
   by ``-(1 + G_m (k_steer + kd) / (k_steer kp)) b`` (2.7 b for the defaults) in a steady
   turn ``J_m w = G_m e``: alpha_dot does not decay.
1. *Lean*: assign ``e'' = a_d = -kp e - kd e'`` and solve eq. (6) for the product that
   gives it: ``w* = (-G_m cos b - I_m cos b sin b ad^2 - a_d) / (J_m sin b)``
   (``sin b >= 0.2`` in the division; beyond the fall threshold only).
2. *Wheel* (u6): the target ``gd* = s_g max(floor, |w*| / ad_cap)`` has a sign ``s_g``
   and a floor fixed at t = 0; ``u6 = -k_roll (gd - gd*) + s_g (k_spin - k_roll) d`` with
   ``d = max(s_g (gd* - gd) - floor, 0)``: the wheel relaxes smoothly to its target, and
   spins up fast when it is more than a floor too slow (a barely rolling start whose lean
   needs a product the steering could only give above ``ad_cap``); the dead band keeps
   wheel-rate noise from being rectified near the target.
   ``floor = max(gd_min, min(gd_floor, floor_frac |gd(0)|))``; ``s_g = sign(gd(0) +
   gd_turn / 2)``, ``gd_turn`` the rolling rate of the lean's steady turn (with the lean's
   growing mode ``e + e'/sqrt(G_m)``) at the steering rate ``max(|ad(0)|, ad_cap)`` in
   ad(0)'s direction (``s_g = sign(gd(0))`` if ``ad(0) = 0``): the wheel keeps its
   direction (it may roll backwards) unless it barely rolls the other way. (At the
   steering rate ``ad(0)`` itself, ``gd_turn`` grows without bound as ``ad(0) -> 0``: a
   takeover mid-run, whose ``ad`` is small and noisy, reversed a fast wheel; found live,
   docs/system.md.)
3. *Steering* (u5): the rate ``ad* = w* / g`` that realises the product with the present
   wheel rate ``g = gd`` (``g = s_g gd_min / 2`` while the wheel is slower than that or
   rolls the other way: never a division by a vanishing number; and never by more than
   gd, which would scale the lean loop's gain by ``gd / g`` and, below about
   ``G_m / (kp + G_m)``, leave gravity uncompensated), limited to ``ad_max``,
   is tracked by backstepping: ``u5 = d(ad*)/dt - k_steer (ad - ad*)`` with ``d(ad*)/dt``
   computed along the motion (``e''`` from the model, ``gd' = u6``).
4. ``u5``, ``u6`` are limited to ``u5_max``, ``u6_max``.

Why it converges. With the exact model and ``g = gd`` (no limit active), eq. (6) gives
exactly ``e'' = -kp e - kd e' - J_m sin b gd eps`` with ``eps = ad - ad*``, and
``eps' = -k_steer eps + 2 I_m cos b ad u5 / (J_m gd)``: a cascade, linear up to the last
term, which is second order at the equilibrium (cos b -> 0). Linearised at the upright
``(e, e', eps, gd - s_g floor) = 0`` the eigenvalues are ``-k_steer``, ``-k_roll`` and the
roots of ``s^2 + kd s + kp`` (-6 +- 2j for the defaults); the offset observer adds a
double root ``-w_bias`` (its errors obey ``x'' + 2 w_b x' + (h1 / G_m) w_b^2 x = 0``,
h1 = G_m at the upright, whatever the controller does: separation). At the equilibrium
``e = e' = 0`` and ``e'' = 0`` force ``w = 0``, hence ``alpha_dot -> 0``, while
``gamma_dot -> s_g floor``. With model mismatch the lean equation becomes (linearised,
``eps = 0``) ``e'' = -(r (kp + G_c) - G_t) e - r kd e'`` with ``r = J_t / J_c`` and G_t,
G_c the plant's and the controller's G_m: for +-10 % on m, R, I_x in both
(``0.90 <= r <= 1.11``, ``|G_t - r G_c| <= 9.4 s^-2``) the stiffness stays >= 30 s^-2
(40 nominal), and the equilibrium is still ``e = w = 0``. Sensor noise and friction give
bounded errors.

Limits. The robot cannot stand still: upright with ``ad = gd = 0`` both inputs drop out of
the lean jerk (eq. 7: ``h2 = h3 = 0``), so the wheel keeps rolling at the floor and the
"rates well below their start" criterion is out of reach for starts that barely roll
(``|gamma_dot(0)| < 2 gd_min``). Authority, and with it noise rejection, scales with the
floor. Drive-torque limits bound how fast a barely rolling, strongly leaning start can
be caught.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .._jit import kernel, where
from ..elementary import cos_k, sincos_k
from ..layout import field_index
from ..model import (
    SAD,
    SB,
    SBD,
    SGD,
    UA,
    UG,
    computed_torque_k,
    lean_acceleration_k,
    reduced_coefficients_k,
)
from .base import Controller

__all__ = ["ImprovedBalanceGains", "IMPROVED", "improved_accelerations"]


def _pos(default: float, doc: str):
    return Field(default, gt=0, allow_inf_nan=False, description=doc)


#: sin(beta) is bounded below by this in the divisions (the simulator's fall threshold
#: beta_min = 0.3 keeps sin(beta) > 0.29; this only matters for states beyond it)
SIN_BETA_MIN = 0.2


class ImprovedBalanceGains(BaseModel):
    """Gains of the improved balance law (all finite and positive)."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    kp: float = _pos(40.0, "lean stiffness of the assigned e'' = -kp e - kd e' [1/s^2]")
    kd: float = _pos(12.0, "lean damping [1/s]")
    k_steer: float = _pos(25.0, "rate of the steering-rate loop [1/s]")
    k_roll: float = _pos(0.7, "rate at which gamma_dot relaxes down to its target [1/s]")
    k_spin: float = _pos(10.0, "rate at which gamma_dot is raised to its target [1/s]")
    gd_floor: float = _pos(1.5, "largest wheel-rate floor [rad/s]")
    floor_frac: float = _pos(0.3, "floor as a fraction of |gamma_dot(0)| (if below gd_floor)")
    gd_min: float = _pos(0.3, "smallest wheel-rate floor [rad/s]")
    ad_cap: float = _pos(1.5, "steering rate above which the wheel-rate target is raised [rad/s]")
    ad_max: float = _pos(6.0, "limit on the steering-rate target [rad/s]")
    u5_max: float = _pos(40.0, "limit on |alpha_ddot| [rad/s^2]")
    u6_max: float = _pos(20.0, "limit on |gamma_ddot| [rad/s^2]")
    w_bias: float = _pos(1.5, "bandwidth of the lean-offset observer (sensor bias) [rad/s]")
    bias_max: float = _pos(0.05, "limit on the lean-offset estimate [rad]")


G = field_index(ImprovedBalanceGains)
G_KP, G_KD, G_K_STEER, G_K_ROLL, G_K_SPIN = G["kp"], G["kd"], G["k_steer"], G["k_roll"], G["k_spin"]
G_GD_FLOOR, G_FLOOR_FRAC, G_GD_MIN = G["gd_floor"], G["floor_frac"], G["gd_min"]
G_AD_CAP, G_AD_MAX, G_U5_MAX, G_U6_MAX = G["ad_cap"], G["ad_max"], G["u5_max"], G["u6_max"]
G_W_BIAS, G_BIAS_MAX = G["w_bias"], G["bias_max"]
#: Memory: the wheel's sign s_g and floor rate (fixed at t = 0), the lean-offset estimate,
#: the time of the last sample and the observer's lean rate z.
C_SG, C_FLOOR, C_B_HAT, C_T_PREV, C_Z = 0, 1, 2, 3, 4
N_MEMORY = 5


@kernel
def _clip(x, lim):
    return np.minimum(np.maximum(x, -lim), lim)


@kernel
def improved_accelerations_k(pc, s, g, sg, floor, b_hat):
    """(u5, u6) of the improved law at (estimated) state s, the lean taken as
    ``beta - b_hat``; sg, floor, b_hat from the memory."""
    kp, kd, k_steer, k_roll, k_spin = g[G_KP], g[G_KD], g[G_K_STEER], g[G_K_ROLL], g[G_K_SPIN]
    ad_cap, ad_max, u5_max, u6_max = g[G_AD_CAP], g[G_AD_MAX], g[G_U5_MAX], g[G_U6_MAX]
    beta, ad, bd, gd = s[SB] - b_hat, s[SAD], s[SBD], s[SGD]
    Gm, Im, Jm = reduced_coefficients_k(pc)
    sb, cb = sincos_k(beta)
    sb = np.maximum(sb, SIN_BETA_MIN)
    e = beta - 0.5 * np.pi
    edd = lean_acceleration_k(pc, beta, ad, gd)  # model lean acceleration, eq. (6)
    # 1. lean: assigned lean acceleration, and the product ad*gd giving it (eq. 6 solved)
    a_d = -kp * e - kd * bd
    num = -Gm * cb - Im * cb * sb * ad * ad - a_d
    w_s = num / (Jm * sb)
    # 2. wheel: a target of fixed sign, at least the floor, raised when the product would
    #    need a steering rate above ad_cap; relaxed at k_roll, plus k_spin on the part of a
    #    shortfall beyond one floor (no rectification of wheel-rate noise near the target)
    gd_t = sg * np.maximum(floor, np.abs(w_s) / ad_cap)
    err_g = gd - gd_t
    deficit = np.maximum(-sg * err_g - floor, 0.0)  # > 0: more than a floor too slow
    u6 = _clip(-k_roll * err_g + sg * (k_spin - k_roll) * deficit, u6_max)
    # 3. steering: the rate that realises the product with the present wheel rate (half
    #    gd_min while the wheel is slower than that or rolls the other way; dividing by
    #    anything larger than gd would cut the lean loop's gain, and below about
    #    G_m / (kp + G_m) of it gravity is no longer compensated)
    ok = sg * gd >= 0.5 * g[G_GD_MIN]
    gdg = where(ok, gd, sg * 0.5 * g[G_GD_MIN])
    dgdg = where(ok, u6, 0.0)
    ad_raw = w_s / gdg
    ad_t = _clip(ad_raw, ad_max)
    # its rate of change along the motion (backstepping feed-forward; the I_m term's
    # dependence on alpha_ddot is left out)
    dnum = (Gm * sb - Im * cos_k(2.0 * beta) * ad * ad + kp) * bd + kd * edd
    dw = dnum / (Jm * sb) - w_s * cb * bd / sb
    dad_t = where(np.abs(ad_raw) <= ad_max, (dw - ad_raw * dgdg) / gdg, 0.0)
    u5 = _clip(dad_t - k_steer * (ad - ad_t), u5_max)
    return u5, u6


@kernel
def lean_offset_update_k(pc, s, g, b_hat, z, dt):
    """One Euler step of the lean-offset observer: ``z`` predicts the lean rate from the
    model (eq. 6 at the corrected lean ``beta - b_hat``), the prediction error moves both::

        z' = e''_model(beta - b_hat) + 2 w_b (bd - z),   b_hat' = -(w_b^2 / G_m) (bd - z)

    With the exact model and a constant offset b the errors (bd - z, b - b_hat) obey
    ``x'' + 2 w_b x' + (h1 / G_m) w_b^2 x = 0`` (h1 of eq. 7, G_m at the upright) whatever
    the controller does. Returns (b_hat, z)."""
    Gm, Im, Jm = reduced_coefficients_k(pc)
    wb = g[G_W_BIAS]
    r = s[SBD] - z
    edd = lean_acceleration_k(pc, s[SB] - b_hat, s[SAD], s[SGD])
    z_new = z + dt * (edd + 2.0 * wb * r)
    b_new = _clip(b_hat - dt * (wb * wb / Gm) * r, g[G_BIAS_MAX])
    return b_new, z_new


@kernel
def _law(t, s, pc, g, ref, cs, u):
    # no observer step at the first sample after init (a start, or a takeover mid-run:
    # the memory starts from the live estimate, not from an update over [0, t])
    dt = where(cs[C_T_PREV] < 0.0, 0.0 * t, t - cs[C_T_PREV])
    b_hat, z = lean_offset_update_k(pc, s, g, cs[C_B_HAT], cs[C_Z], dt)
    cs[C_B_HAT] = b_hat
    cs[C_T_PREV] = t
    cs[C_Z] = z
    u5, u6 = improved_accelerations_k(pc, s, g, cs[C_SG], cs[C_FLOOR], b_hat)
    u1, u2 = computed_torque_k(pc, s[SB] - b_hat, s[SAD], s[SBD], s[SGD], u5, u6)
    u[UA] = u1
    u[UG] = u2


@kernel
def _init(s, pc, g, ref, cs):
    beta, ad, bd, gd0 = s[SB], s[SAD], s[SBD], s[SGD]
    Gm, Im, Jm = reduced_coefficients_k(pc)
    sb, cb = sincos_k(beta)
    # product ad*gd the lean asks for (gravity, centripetal, and the lean's growing mode)
    P = -Gm * cb - Im * cb * sb * ad * ad + np.sqrt(Gm) * bd
    # sign(gd0 + gd_turn / 2) times ac^2, gd_turn = P / (Jm sb ac): the rolling direction
    # of the lean's turn unless the wheel already rolls the other way at least half as
    # fast. ac: the steering rate in alpha_dot's direction, at least ad_cap (the law steers
    # that fast at once); with alpha_dot itself, gd_turn grew without bound as alpha_dot
    # -> 0, and a takeover of a fast wheel with a small, noisy alpha_dot reversed it
    ac = where(ad >= 0.0, np.maximum(ad, g[G_AD_CAP]), np.minimum(ad, -g[G_AD_CAP]))
    X = gd0 * ac * ac * Jm * sb + 0.5 * P * ac
    X = where((X == 0.0) | (ad == 0.0), gd0, X)
    cs[C_SG] = where(X >= 0.0, 1.0, -1.0)
    gd_floor, floor_frac, gd_min = g[G_GD_FLOOR], g[G_FLOOR_FRAC], g[G_GD_MIN]
    cs[C_FLOOR] = np.maximum(gd_min, np.minimum(gd_floor, floor_frac * np.abs(gd0)))
    cs[C_B_HAT] = 0.0 * gd0  # lean offset estimate
    cs[C_T_PREV] = 0.0 * gd0 - 1.0  # time of the last sample; < 0: none yet
    cs[C_Z] = bd  # the observer's lean rate


IMPROVED = Controller(
    task="balance",
    name="improved",
    plant="torque",
    gains=ImprovedBalanceGains,
    law=_law,
    init=_init,
    n_memory=N_MEMORY,
    describe="lean PD realised through alpha_dot*gamma_dot by a backstepped steering-rate "
             "loop; wheel rate relaxed to a floor; lean-offset (sensor bias) estimate",
    extra={"stateful": True},
    lanes=True,
)


# ----------------------------------------------------------------- analysis helpers
def improved_accelerations(params, s: np.ndarray, gains: ImprovedBalanceGains | None = None,
                           s0: np.ndarray | None = None, lean_offset: float = 0.0):
    """(u5, u6) of the law for states of shape (..., 8), with the memory written by the
    law's init at ``s0`` (default ``s``) and the lean-offset estimate ``lean_offset``."""
    from ..model import phys_array

    g = IMPROVED.gain_vector(gains)
    sc = np.moveaxis(np.asarray(s, dtype=float), -1, 0)
    s0c = sc if s0 is None else np.moveaxis(np.asarray(s0, dtype=float), -1, 0)
    pc = phys_array(params)
    cs = np.zeros((IMPROVED.n_memory,) + np.shape(s0c[SGD]))
    _init(s0c, pc, g, np.zeros(1), cs)
    return improved_accelerations_k(pc, sc, g, cs[C_SG], cs[C_FLOOR], lean_offset)
