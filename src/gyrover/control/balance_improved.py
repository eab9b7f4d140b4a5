"""Balance control, improved: exact lean linearisation steered by alpha_dot (task "balance").

Plant: the torque model of eq. (1), like the paper law (:mod:`gyrover.control.balance`).
The law computes the accelerations ``u5 = alpha_ddot``, ``u6 = gamma_ddot`` of eq. (6)
and realises them with the computed-torque transform (:func:`gyrover.model.computed_torque_k`)
using the *controller's* model parameters.

Why not Prop. 1. The lean is third-order in the inputs (eq. 7, corrected)::

    e = beta - pi/2,   e'' = -G_m cos b - I_m cos b sin b ad^2 - J_m sin b ad gd   (eq. 6)
    e''' = h1 e' + h2 u5 + h3 u6
    h2 = -I_m sin 2b ad - J_m sin b gd,      h3 = -J_m sin b ad

Prop. 1 lets ``alpha_dot`` decay and divides by ``h3``, which vanishes with it: the
command grows without bound as the run proceeds and any noise is amplified by 1/ad.

This law
--------
1. *Roll schedule* (u6): the wheel rate relaxes to a floor of fixed sign,
   ``u6_ref = -k_roll (gd - s_g floor)``, ``s_g = sign(gamma_dot(0))`` (+ at 0) and
   ``floor = max(gd_min, min(gd_floor, floor_frac |gamma_dot(0)|))`` fixed at t = 0.
   The floor is never zero: the lean is steered by the product ``ad gd`` and needs speed.
2. *Lean* (u5): the lean jerk is assigned, ``e''' = v = -(c0 e + c1 e' + c2 e'')`` with
   ``e''`` computed from the model (eq. 6), not measured, and characteristic polynomial
   ``(s + p)(s^2 + 2 zeta w s + w^2)``.
3. *Allocation*: ``h2 u5 + h3 u6 = v - h1 e'`` is solved in the damped least-squares
   sense around ``(0, u6_ref)``::

       q   = v - h1 e' - h3 u6_ref
       den = h2^2 + w_roll h3^2 + reg
       u5  = h2 q / den,   u6 = u6_ref + w_roll h3 q / den

   No division by a quantity that can vanish: ``den >= reg > 0``. When the wheel rolls
   (|h2| = J_m |gd| >> sqrt(reg)) this is ``u5 = q / h2``, the exact linearisation of
   the lean through the steering rate; when the wheel hardly rolls and alpha_dot is
   large, the drive helps (the Prop. 1 mechanism); when both are small the command is
   bounded instead of singular.
4. ``u5``, ``u6`` are saturated at ``u5_max``, ``u6_max``.

The lean subsystem is exactly linear when the model is exact (``reg`` only scales the
loop gain by ``h2^2 / (h2^2 + reg)``). At the end e, e', e'' -> 0 and e'' = 0 forces
``ad gd -> 0`` at upright, so ``alpha_dot -> 0`` while ``gamma_dot -> s_g floor``.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .._jit import kernel, where
from ..model import computed_torque_k, lean_acceleration_k, reduced_coefficients_k
from .base import Controller, register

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


@kernel
def _clip(x, lim):
    return np.minimum(np.maximum(x, -lim), lim)


@kernel
def improved_accelerations_k(pc, s, g, sg, floor):
    """(u5, u6) of the improved law at (estimated) state s; sg, floor from the memory."""
    kp, kd, k_steer, k_roll, k_spin = g[0], g[1], g[2], g[3], g[4]
    ad_cap, ad_max, u5_max, u6_max = g[8], g[9], g[10], g[11]
    beta, ad, bd, gd = s[3], s[5], s[6], s[7]
    Gm, Im, Jm = reduced_coefficients_k(pc)
    sb = np.maximum(np.sin(beta), SIN_BETA_MIN)
    cb = np.cos(beta)
    e = beta - 0.5 * np.pi
    edd = lean_acceleration_k(pc, beta, ad, gd)  # model lean acceleration, eq. (6)
    # 1. lean: assigned lean acceleration, and the product ad*gd giving it (eq. 6 solved)
    a_d = -kp * e - kd * bd
    num = -Gm * cb - Im * cb * sb * ad * ad - a_d
    w_s = num / (Jm * sb)
    # 2. wheel: a target of fixed sign, at least the floor, raised when the product would
    #    need a steering rate above ad_cap; fast towards the target from below, slow above
    gd_t = sg * np.maximum(floor, np.abs(w_s) / ad_cap)
    err_g = gd - gd_t
    u6 = _clip(-where(sg * err_g < 0.0, k_spin, k_roll) * err_g, u6_max)
    # 3. steering: the rate that realises the product with the present wheel rate (the
    #    floor while the wheel is slower than that or rolls the other way)
    ok = sg * gd >= floor
    gdg = where(ok, gd, sg * floor)
    dgdg = where(ok, u6, 0.0)
    ad_raw = w_s / gdg
    ad_t = _clip(ad_raw, ad_max)
    # its rate of change along the motion (backstepping feed-forward; the I_m term's
    # dependence on alpha_ddot is left out)
    dnum = (Gm * sb - Im * np.cos(2.0 * beta) * ad * ad + kp) * bd + kd * edd
    dw = dnum / (Jm * sb) - w_s * cb * bd / sb
    dad_t = where(np.abs(ad_raw) <= ad_max, (dw - ad_raw * dgdg) / gdg, 0.0)
    u5 = _clip(dad_t - k_steer * (ad - ad_t), u5_max)
    return u5, u6


@kernel
def _law(t, s, pc, g, ref, cs, u):
    u5, u6 = improved_accelerations_k(pc, s, g, cs[0], cs[1])
    u1, u2 = computed_torque_k(pc, s[3], s[5], s[6], s[7], u5, u6)
    u[0] = u1
    u[1] = u2


@kernel
def _init(s, pc, g, ref, cs):
    beta, ad, bd, gd0 = s[3], s[5], s[6], s[7]
    Gm, Im, Jm = reduced_coefficients_k(pc)
    sb = np.sin(beta)
    cb = np.cos(beta)
    # product ad*gd the lean asks for (gravity, centripetal, and the lean's growing mode)
    P = -Gm * cb - Im * cb * sb * ad * ad + np.sqrt(Gm) * bd
    # sign(gd0 + gd_turn / 2) times ad^2, gd_turn = P / (Jm sb ad): the rolling direction
    # of the lean's turn unless the wheel already rolls the other way at least half as fast
    X = gd0 * ad * ad * Jm * sb + 0.5 * P * ad
    X = where(X == 0.0, gd0, X)
    cs[0] = where(X >= 0.0, 1.0, -1.0)
    gd_floor, floor_frac, gd_min = g[5], g[6], g[7]
    cs[1] = np.maximum(gd_min, np.minimum(gd_floor, floor_frac * np.abs(gd0)))


IMPROVED = register(
    Controller(
        task="balance",
        name="improved",
        plant="torque",
        gains=ImprovedBalanceGains,
        law=_law,
        init=_init,
        n_memory=2,
        describe="exact lean linearisation through alpha_dot, wheel rate relaxed to a floor, "
                 "damped least-squares allocation (no singular division)",
    )
)


# ----------------------------------------------------------------- analysis helpers
def improved_accelerations(params, s: np.ndarray, gains: ImprovedBalanceGains | None = None,
                           s0: np.ndarray | None = None):
    """(u5, u6) of the law for states of shape (..., 8); memory from ``s0`` (default ``s``)."""
    from ..model import phys_array

    g = IMPROVED.gain_vector(gains)
    sc = np.moveaxis(np.asarray(s, dtype=float), -1, 0)
    s0c = sc if s0 is None else np.moveaxis(np.asarray(s0, dtype=float), -1, 0)
    pc = phys_array(params)
    cs = np.zeros((2,) + np.shape(s0c[7]))
    _init(s0c, pc, g, np.zeros(1), cs)
    return improved_accelerations_k(pc, sc, g, cs[0], cs[1])
