"""Position (point-to-point) control, paper Sec. 5 (Proposition 2) and Sec. 7.2.

Plant: the velocity-command model of eq. (18): ``u = [u_alpha, u_gamma]`` are the
commanded steering (precession) rate ``alpha_dot`` and wheel rate ``gamma_dot``,
tracked exactly. The contact point A moves by eq. (17); the lean obeys (eq. 18 with
the I_m term corrected, ``alpha_dot`` squared)::

    beta'' = -G_m cos b - I_m cos b sin b u_alpha^2 - J_m sin b u_alpha u_gamma

Controllers registered here (task ``"position"``):

``paper``
    Proposition 2 as published, eqs. (20)-(22), with ``Sgn`` of eq. (21)::

        sigma   = beta - pi/2 + beta_dot
        u_alpha = -k3 Sgn(cos psi) Sgn(sigma)
        u_gamma = -(k4 e + u_k) Sgn(cos psi)
        f1  = |G_m cos b + I_m cos b sin b k3^2|
        u_k = |2 sigma + f1| / (J_m sin b k3)

    with ``e, psi`` of eq. (19) (:mod:`gyrover.control.geometry`) measured from the goal.
``paper-tanh``
    The same with ``Sgn`` replaced by ``Tanh`` of eq. (30),
    ``Tanh(x) = (1 - exp(-k6 x)) / (1 + exp(-k6 x)) = tanh(k6 x / 2)`` (Sec. 7.2).
``improved``
    A cascade designed for this plant (see ``docs/controllers.md``): line-of-sight
    guidance onto a line through the goal with a speed schedule, and an inner lean loop
    that inverts the lean dynamics through the product ``u_alpha u_gamma``. Its kernels
    (:func:`improved_inputs_k`) are shared with the line and route controllers.

Every controller saturates its commands at the actuator limits ``|u_alpha| <=
alpha_dot_max`` and ``|u_gamma| <= gamma_dot_max`` (gain fields). For the published laws
the limits are those of the paper's constraints: ``k3 < alpha_dot_max`` (so the steering
command never saturates) and, for Prop. 3, ``k5 < gamma_dot_max``; only ``u_gamma`` of
Prop. 2 (``k4 e + u_k``, unbounded in the paper) can meet its limit.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from .._jit import kernel, where
from ..elementary import atan_k, cos_k, hypot_k, sin_k
from ..elementary import tanh_k as _tanh
from ..model import reduced_coefficients_k
from .base import Controller
from .geometry import polar_error_k, segment_frame_k, wrap_k

__all__ = [
    "PaperPositionGains",
    "PaperTanhPositionGains",
    "ImprovedGains",
    "sgn_k",
    "step_k",
    "tanh_k",
    "uanh_k",
    "sat_k",
    "paper_uk_k",
    "lean_steering_k",
    "improved_inputs_k",
    "prop2_v1",
    "prop2_v1_dot_bound",
    "prop2_in_domain",
    "PAPER",
    "PAPER_TANH",
    "IMPROVED",
]

HALF_PI = 0.5 * np.pi


# ------------------------------------------------------------- switching functions
@kernel
def sgn_k(x):
    """``Sgn`` of eq. (21): 1 if x >= 0 else -1."""
    return where(x >= 0.0, 1.0, -1.0)


@kernel
def step_k(x):
    """``Theta`` of eq. (26): 1 if x >= 0 else 0."""
    return where(x >= 0.0, 1.0, 0.0)


@kernel
def tanh_k(x, k6):
    """``Tanh`` of eq. (30): (1 - exp(-k6 x)) / (1 + exp(-k6 x)), computed as tanh(k6 x/2)."""
    return _tanh(0.5 * k6 * x)


@kernel
def uanh_k(x, k7):
    """``Uanh`` of eq. (31): 1 / (1 + exp(-k7 x)), computed as (1 + tanh(k7 x/2)) / 2."""
    return 0.5 * (1.0 + _tanh(0.5 * k7 * x))


@kernel
def sat_k(x, lim):
    """x limited to [-lim, lim]."""
    return np.minimum(np.maximum(x, -lim), lim)


@kernel
def paper_uk_k(pc, beta, sig, k3):
    """``u_k`` of eq. (22) as printed: ``|2 sigma + f1| / (J_m sin b k3)``,
    ``f1 = |G_m cos b + I_m cos b sin b k3^2|``."""
    Gm, Im, Jm = reduced_coefficients_k(pc)
    cb = cos_k(beta)
    sb = sin_k(beta)
    f1 = np.abs(Gm * cb + Im * cb * sb * k3 * k3)
    return np.abs(2.0 * sig + f1) / (Jm * sb * k3)


# ------------------------------------------------------------------ published laws
def _check_k3_k4(k3: float, k4: float, alpha_dot_max: float) -> None:
    if not k3 > 2.0:
        raise ValueError(f"k3 must be > 2 (Prop. 2), got {k3}")
    if not k3 < alpha_dot_max:
        raise ValueError(f"k3 must be < alpha_dot_max = {alpha_dot_max} (Prop. 2), got {k3}")
    if not 0.0 < k4 < k3 - 1.0:
        raise ValueError(f"k4 must satisfy 0 < k4 < k3 - 1 = {k3 - 1.0} (Prop. 2), got {k4}")


class PaperPositionGains(BaseModel):
    """Gains of Proposition 2 (eqs. 20-22) and the actuator limits."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    k3: float = Field(2.5, allow_inf_nan=False,
                      description="steering-rate magnitude [rad/s]; 2 < k3 < alpha_dot_max")
    k4: float = Field(1.0, allow_inf_nan=False,
                      description="distance gain of u_gamma [rad/(s m)]; 0 < k4 < k3 - 1")
    alpha_dot_max: float = Field(4.0, gt=0, allow_inf_nan=False,
                                 description="steering-rate limit |u_alpha| [rad/s]")
    gamma_dot_max: float = Field(20.0, gt=0, allow_inf_nan=False,
                                 description="wheel-rate limit |u_gamma| [rad/s]")

    @model_validator(mode="after")
    def _paper_constraints(self):
        _check_k3_k4(self.k3, self.k4, self.alpha_dot_max)
        return self


class PaperTanhPositionGains(PaperPositionGains):
    """Gains of the Sec. 7.2 variant: Prop. 2 with Tanh (eq. 30) of slope k6."""

    k6: float = Field(10.0, gt=0, allow_inf_nan=False, description="slope of Tanh, eq. (30)")


@kernel
def _paper_core(s, pc, ref, k3, k4, sw_c, sw_s):
    e, theta, psi = polar_error_k(s[0], s[1], s[2], ref[0], ref[1])
    sig = s[3] - HALF_PI + s[6]
    uk = paper_uk_k(pc, s[3], sig, k3)
    return -k3 * sw_c * sw_s, -(k4 * e + uk) * sw_c


@kernel
def _paper_law(t, s, pc, g, ref, cs, u):
    e, theta, psi = polar_error_k(s[0], s[1], s[2], ref[0], ref[1])
    sig = s[3] - HALF_PI + s[6]
    ua, ug = _paper_core(s, pc, ref, g[0], g[1], sgn_k(cos_k(psi)), sgn_k(sig))
    u[0] = sat_k(ua, g[2])
    u[1] = sat_k(ug, g[3])


@kernel
def _paper_tanh_law(t, s, pc, g, ref, cs, u):
    e, theta, psi = polar_error_k(s[0], s[1], s[2], ref[0], ref[1])
    sig = s[3] - HALF_PI + s[6]
    k6 = g[4]
    ua, ug = _paper_core(s, pc, ref, g[0], g[1], tanh_k(cos_k(psi), k6), tanh_k(sig, k6))
    u[0] = sat_k(ua, g[2])
    u[1] = sat_k(ug, g[3])


@kernel
def _no_init(s, pc, g, ref, cs):
    cs[0] = 0.0 * s[0]


PAPER = Controller(
    task="position", name="paper", plant="velocity", gains=PaperPositionGains,
    law=_paper_law, init=_no_init, n_memory=1,
    describe="Prop. 2 as published (eqs. 20-22, Sgn of eq. 21), velocity plant eq. (18)",
)
PAPER_TANH = Controller(
    task="position", name="paper-tanh", plant="velocity", gains=PaperTanhPositionGains,
    law=_paper_tanh_law, init=_no_init, n_memory=1,
    describe="Prop. 2 with Tanh (eq. 30, slope k6) in place of Sgn, Sec. 7.2",
)


# ------------------------------------------------------- the proof of Prop. 2, checked
def prop2_v1(beta, beta_dot):
    """``V1`` of eq. (23): ``(e^2 + sigma^2)/2``, ``e = beta - pi/2``, ``sigma = e + beta_dot``."""
    e = np.asarray(beta, dtype=float) - HALF_PI
    sig = e + np.asarray(beta_dot, dtype=float)
    return 0.5 * (e * e + sig * sig)


def prop2_v1_dot_bound(beta, beta_dot):
    """The bound on ``V1'`` that the proof of Prop. 2 can show: ``-(beta - pi/2)^2 - sigma^2``.

    From ``V1' = (beta - pi/2) beta_dot + sigma (beta_dot + beta'')`` and
    ``sigma beta'' <= -2 sigma^2`` (with the corrected ``u_k``). The paper prints
    ``-(beta - pi/2)^2 - beta_dot^2 - sigma^2``, which does not follow (docs/errata.md).
    """
    e = np.asarray(beta, dtype=float) - HALF_PI
    sig = e + np.asarray(beta_dot, dtype=float)
    return -(e * e) - sig * sig


def prop2_in_domain(beta, beta_dot) -> np.ndarray:
    """Starts whose lean the proof of Prop. 2 keeps in ``(0, pi)``: ``sqrt(2 V1(0)) < pi/2``.

    ``V1 >= (beta - pi/2)^2 / 2`` gives ``|beta - pi/2| <= sqrt(2 V1(0))`` along the closed
    loop (``V1`` does not increase). The paper prints ``sqrt(V1(0))`` and the domain
    ``sqrt((beta - pi/2)^2 + sigma^2 / 2) < pi/2``, which admits starts whose bound reaches
    ``beta = 0`` or ``pi`` (docs/errata.md).
    """
    b = np.asarray(beta, dtype=float)
    return (0.0 < b) & (b < np.pi) & (np.sqrt(2.0 * prop2_v1(beta, beta_dot)) < HALF_PI)


# ------------------------------------------------------------------ improved design
class ImprovedGains(BaseModel):
    """Gains and limits of the improved controllers (position, line and route).

    See ``docs/controllers.md`` for the design. Lengths in m, speeds in m/s, rates in
    rad/s; the wheel-rate command is ``u_gamma = v / R``.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")
    alpha_dot_max: float = Field(4.0, gt=0, allow_inf_nan=False,
                                 description="steering-rate limit |u_alpha| [rad/s]")
    gamma_dot_max: float = Field(20.0, gt=0, allow_inf_nan=False,
                                 description="wheel-rate limit |u_gamma| [rad/s]")
    v_cruise: float = Field(1.0, gt=0, allow_inf_nan=False,
                            description="rolling speed far from the goal [m/s]")
    v_min: float = Field(0.4, gt=0, allow_inf_nan=False,
                         description="lowest rolling speed, used at the goal [m/s]")
    slow_radius: float = Field(2.0, gt=0, allow_inf_nan=False,
                               description="distance to go over which the speed ramps [m]")
    lookahead: float = Field(0.6, gt=0, allow_inf_nan=False,
                             description="line-of-sight lookahead distance [m]")
    k_heading: float = Field(2.0, gt=0, allow_inf_nan=False,
                             description="heading-error gain of the guidance [1/s]")
    turn_rate_max: float = Field(2.0, gt=0, allow_inf_nan=False,
                                 description="limit on the guidance yaw-rate demand [rad/s]")
    lean_max: float = Field(0.35, gt=0, lt=1.0, allow_inf_nan=False,
                            description="limit on the reference lean |beta_ref - pi/2| [rad]")
    lean_bandwidth: float = Field(7.0, gt=0, allow_inf_nan=False,
                                  description="natural frequency of the lean loop [rad/s]")
    lean_damping: float = Field(1.0, gt=0, allow_inf_nan=False,
                                description="damping ratio of the lean loop")
    overshoot: float = Field(1.0, gt=0, allow_inf_nan=False,
                             description="distance past the goal before turning back [m]")
    latch_band: float = Field(0.6, gt=0, lt=np.pi, allow_inf_nan=False,
                              description="turn-direction hysteresis near a reversed heading [rad]")
    authority: float = Field(0.6, gt=0, le=1.0, allow_inf_nan=False,
                             description="fraction of alpha_dot_max the lean recovery may use")

    @model_validator(mode="after")
    def _consistent(self):
        if not self.v_min < self.v_cruise:
            raise ValueError(f"v_min ({self.v_min}) must be < v_cruise ({self.v_cruise})")
        if not self.turn_rate_max < self.alpha_dot_max:
            raise ValueError(
                f"turn_rate_max ({self.turn_rate_max}) must be < alpha_dot_max "
                f"({self.alpha_dot_max}): the lean loop needs steering authority of its own"
            )
        return self


@kernel
def lean_steering_k(pc, beta, beta_dot, ug, lean_ref, wn, zeta, ua_max):
    """Steering-rate command that makes the lean follow ``pi/2 + lean_ref``.

    The lean obeys (eq. 18, corrected) ``beta'' = -G_m cb - I_m cb sb ua^2 - J_m sb ua ug``:
    for a wheel rate ``ug != 0`` it is set by ``ua`` directly. The law asks for
    ``beta'' = -wn^2 (beta - pi/2 - lean_ref) - 2 zeta wn beta_dot`` and solves the quadratic
    ``a ua^2 + b ua + c = 0`` (``a = I_m cb sb``, ``b = J_m sb ug``, ``c = G_m cb + beta''``)
    for the root that continues the linear solution ``-c/b``; without a real root it takes
    the vertex ``-b/(2a)`` (the most lean acceleration available). The result is limited
    to ``|ua| <= ua_max``.
    """
    Gm, Im, Jm = reduced_coefficients_k(pc)
    return _lean_steering_c(Gm, Im, Jm, beta, beta_dot, ug, lean_ref, wn, zeta, ua_max)


@kernel
def _lean_steering_c(Gm, Im, Jm, beta, beta_dot, ug, lean_ref, wn, zeta, ua_max):
    cb = cos_k(beta)
    sb = sin_k(beta)
    bdd = -wn * wn * (beta - HALF_PI - lean_ref) - 2.0 * zeta * wn * beta_dot
    a = Im * cb * sb
    b = Jm * sb * ug
    c = Gm * cb + bdd
    disc = b * b - 4.0 * a * c
    sq = np.sqrt(np.maximum(disc, 0.0))
    bs = where(b >= 0.0, 1.0, -1.0)
    root = -2.0 * c / (b + bs * sq)
    a_safe = where(np.abs(a) > 1e-12, a, 1e-12)
    ua = where(disc >= 0.0, root, -b / (2.0 * a_safe))
    return sat_k(ua, ua_max)


@kernel
def steady_lean_k(pc, ua, ug):
    """Lean ``beta - pi/2`` of a steady turn at rates (ua, ug): beta'' = 0 in eq. (18).

    ``tan(lean) (G_m + I_m cos(lean) ua^2) = J_m ua ug``, solved with cos(lean) ~ 1 in the
    small I_m term.
    """
    Gm, Im, Jm = reduced_coefficients_k(pc)
    return atan_k(Jm * ua * ug / (Gm + Im * ua * ua))


@kernel
def improved_inputs_k(s, pc, g, x1, y1, x2, y2, sd, latch, dist_extra):
    """Improved law: follow the line P1 -> P2 towards P2 (``sd = +1``) or the same line
    travelled backwards (``sd = -1``), with the lean loop inside.

    Returns ``(ua, ug, err, s_t)``: the commands, the raw heading error (for the
    turn-direction latch) and the along-track position past P2 in the travel direction.
    ``latch`` (+1/-1) fixes the turning direction while the heading error is within
    ``latch_band`` of pi; ``dist_extra`` is path length still to go after P2 (route).
    """
    ua_max, ug_max = g[0], g[1]
    v_cruise, v_min, slow_radius = g[2], g[3], g[4]
    look, k_h, w_max, lean_max = g[5], g[6], g[7], g[8]
    wn, zeta, band, auth = g[9], g[10], g[12], g[13]
    R = pc[1]
    Gm, Im, Jm = reduced_coefficients_k(pc)
    x, y, alpha, beta, beta_dot = s[0], s[1], s[2], s[3], s[6]
    s_al, lat, phi, L = segment_frame_k(x, y, x1, y1, x2, y2)
    phi_t = where(sd > 0.0, phi, phi + np.pi)
    s_t = sd * s_al
    lat_t = sd * lat
    # line-of-sight guidance: aim at the point `look` ahead on the line, or, once the
    # goal is nearer than that, at the goal itself (the lookahead shrinks to the
    # distance to go, down to look / 4)
    look_eff = np.minimum(np.maximum(-s_t, 0.25 * look), look)
    shrinking = (-s_t < look) & (-s_t > 0.25 * look)
    alpha_d = phi_t - atan_k(lat_t / look_eff)
    err = wrap_k(alpha_d - alpha)
    flip = (np.abs(err) >= np.pi - band) & (err * latch < 0.0)
    err_eff = where(flip, err + 2.0 * np.pi * latch, err)
    # speed: ramps with the distance still to go and drops when the heading is wrong;
    # then at least the speed the lean needs for authority (|sin lean| grows -> faster)
    dist = hypot_k(x - x2, y - y2) + dist_extra
    v = v_min + (v_cruise - v_min) * np.minimum(dist / slow_radius, 1.0)
    align = 0.5 * (1.0 + cos_k(err))
    v = v_min + (v - v_min) * align * align
    ug = v / R
    lean = beta - HALF_PI
    ug_lean = np.abs(Gm * sin_k(lean)) / (Jm * cos_k(lean) * auth * ua_max)
    ug = np.minimum(np.maximum(ug, ug_lean), ug_max)
    v = R * ug
    # feed-forward: rate of alpha_d along the motion
    lat_dot = v * sin_k(alpha - phi_t)
    look_dot = where(shrinking, -v * cos_k(alpha - phi_t), 0.0 * v)
    w_ff = -(look_eff * lat_dot - lat_t * look_dot) / (look_eff * look_eff + lat_t * lat_t)
    w_g = sat_k(k_h * err_eff + w_ff, w_max)
    # lean reference for that turn, and the lean loop
    lean_ref = sat_k(atan_k(Jm * w_g * ug / (Gm + Im * w_g * w_g)), lean_max)
    ua = _lean_steering_c(Gm, Im, Jm, beta, beta_dot, ug, lean_ref, wn, zeta, ua_max)
    return ua, ug, err, s_t


@kernel
def update_latch_k(err, latch, band):
    """Turn-direction latch: follows sign(err) unless |err| is within ``band`` of pi."""
    return where(np.abs(err) < np.pi - band, where(err >= 0.0, 1.0, -1.0), latch)


@kernel
def _improved_init(s, pc, g, ref, cs):
    # approach line: from the start point to the goal (heading alpha if already there)
    e = hypot_k(ref[0] - s[0], ref[1] - s[1])
    far = e > 1e-9
    cs[0] = where(far, s[0], ref[0] - cos_k(s[2]))
    cs[1] = where(far, s[1], ref[1] - sin_k(s[2]))
    cs[2] = 1.0 + 0.0 * s[0]
    ua, ug, err, s_t = improved_inputs_k(s, pc, g, cs[0], cs[1], ref[0], ref[1], cs[2],
                                         1.0 + 0.0 * s[0], 0.0)
    cs[3] = where(err >= 0.0, 1.0, -1.0)


@kernel
def _improved_law(t, s, pc, g, ref, cs, u):
    ua, ug, err, s_t = improved_inputs_k(s, pc, g, cs[0], cs[1], ref[0], ref[1], cs[2], cs[3],
                                         0.0)
    u[0] = ua
    u[1] = ug
    cs[3] = update_latch_k(err, cs[3], g[12])
    # past the goal by more than `overshoot`: turn back along the same line
    cs[2] = where(s_t > g[11], -cs[2], cs[2])


IMPROVED = Controller(
    task="position", name="improved", plant="velocity", gains=ImprovedGains,
    law=_improved_law, init=_improved_init, n_memory=4,
    describe="line-of-sight guidance through the goal + lean-inversion loop, shuttles "
             "through the goal after reaching it (docs/controllers.md)",
    extra={"stateful": True},
)
