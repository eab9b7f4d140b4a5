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
from ..elementary import atan2_k, atan_k, cos_k, hypot_k, sat_k, sin_k, sincos_k
from ..elementary import tanh_k as _tanh
from ..layout import field_index
from ..model import SA, SB, SBD, SX, SY, UA, UG, reduced_coefficients_k
from ..params import P_R
from .base import C_UNUSED, Controller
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
#: ``plan_g`` of :func:`improved_inputs_k` that turns turn planning off
NO_PLAN = (0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0)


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
def paper_uk_k(pc, beta, sig, k3):
    """``u_k`` of eq. (22) as printed: ``|2 sigma + f1| / (J_m sin b k3)``,
    ``f1 = |G_m cos b + I_m cos b sin b k3^2|``."""
    Gm, Im, Jm = reduced_coefficients_k(pc)
    sb, cb = sincos_k(beta)
    f1 = np.abs(Gm * cb + Im * cb * sb * k3 * k3)
    return np.abs(2.0 * sig + f1) / (Jm * sb * k3)


# ------------------------------------------------------------------ published laws
def _check_k3_k4(k3: float, k4: float, alpha_dot_max: float) -> None:
    if not k3 > 2.0:
        raise ValueError(f"k3 must be > 2 (Prop. 2), got {k3}")
    if not k3 < alpha_dot_max:
        raise ValueError(f"k3 must be < alpha_dot_max = {alpha_dot_max} (Prop. 2), got {k3}: "
                         "lower k3 or raise alpha_dot_max above it")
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


#: Gain indices of the published laws (the Tanh variant extends the Sgn one's layout).
GP = field_index(PaperTanhPositionGains, base=PaperPositionGains)
GP_K3, GP_K4, GP_K6 = GP["k3"], GP["k4"], GP["k6"]
GP_ALPHA_DOT_MAX, GP_GAMMA_DOT_MAX = GP["alpha_dot_max"], GP["gamma_dot_max"]
#: Reference of the position task: the goal (x, y) [m].
RF_GOAL_X, RF_GOAL_Y = 0, 1
N_REF = 2


@kernel
def _paper_core(s, pc, ref, k3, k4, sw_c, sw_s):
    e, theta, psi = polar_error_k(s[SX], s[SY], s[SA], ref[RF_GOAL_X], ref[RF_GOAL_Y])
    sig = s[SB] - HALF_PI + s[SBD]
    uk = paper_uk_k(pc, s[SB], sig, k3)
    return -k3 * sw_c * sw_s, -(k4 * e + uk) * sw_c


@kernel
def _paper_law(t, s, pc, g, ref, cs, u):
    e, theta, psi = polar_error_k(s[SX], s[SY], s[SA], ref[RF_GOAL_X], ref[RF_GOAL_Y])
    sig = s[SB] - HALF_PI + s[SBD]
    ua, ug = _paper_core(s, pc, ref, g[GP_K3], g[GP_K4], sgn_k(cos_k(psi)), sgn_k(sig))
    u[UA] = sat_k(ua, g[GP_ALPHA_DOT_MAX])
    u[UG] = sat_k(ug, g[GP_GAMMA_DOT_MAX])


@kernel
def _paper_tanh_law(t, s, pc, g, ref, cs, u):
    e, theta, psi = polar_error_k(s[SX], s[SY], s[SA], ref[RF_GOAL_X], ref[RF_GOAL_Y])
    sig = s[SB] - HALF_PI + s[SBD]
    k6 = g[GP_K6]
    ua, ug = _paper_core(s, pc, ref, g[GP_K3], g[GP_K4], tanh_k(cos_k(psi), k6),
                         tanh_k(sig, k6))
    u[UA] = sat_k(ua, g[GP_ALPHA_DOT_MAX])
    u[UG] = sat_k(ug, g[GP_GAMMA_DOT_MAX])


@kernel
def _no_init(s, pc, g, ref, cs):
    cs[C_UNUSED] = 0.0 * s[SX]


PAPER = Controller(
    task="position", name="paper", plant="velocity", gains=PaperPositionGains,
    law=_paper_law, init=_no_init, n_memory=1,
    describe="Prop. 2 as published (eqs. 20-22, Sgn of eq. 21), velocity plant eq. (18)",
    lanes=True,
)
PAPER_TANH = Controller(
    task="position", name="paper-tanh", plant="velocity", gains=PaperTanhPositionGains,
    law=_paper_tanh_law, init=_no_init, n_memory=1,
    describe="Prop. 2 with Tanh (eq. 30, slope k6) in place of Sgn, Sec. 7.2",
    lanes=True,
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


#: Gain indices of the improved laws; the line and route gains extend this layout.
G = field_index(ImprovedGains)
G_ALPHA_DOT_MAX, G_GAMMA_DOT_MAX = G["alpha_dot_max"], G["gamma_dot_max"]
G_V_CRUISE, G_V_MIN, G_SLOW_RADIUS = G["v_cruise"], G["v_min"], G["slow_radius"]
G_LOOKAHEAD, G_K_HEADING, G_TURN_RATE_MAX = G["lookahead"], G["k_heading"], G["turn_rate_max"]
G_LEAN_MAX, G_LEAN_BANDWIDTH, G_LEAN_DAMPING = (
    G["lean_max"], G["lean_bandwidth"], G["lean_damping"])
G_OVERSHOOT, G_LATCH_BAND, G_AUTHORITY = G["overshoot"], G["latch_band"], G["authority"]
#: Memory of the improved position law: the approach line's start point, the direction of
#: travel along it (+1 towards the goal) and the turn-direction latch.
C_X1, C_Y1, C_DIR, C_LATCH = 0, 1, 2, 3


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
    sb, cb = sincos_k(beta)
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
def steady_turn_rate_k(pc, v, lean):
    """Yaw rate [rad/s] of the steady turn at speed ``v = R u_gamma`` with lean ``lean``.

    A steady turn of the disk (beta'' = 0 in eq. 18, ``delta = beta - pi/2``, ``w = u_alpha``)
    satisfies exactly ``G_m tan(delta) + I_m sin(delta) w^2 = J_m (v / R) w``. This returns the
    smaller positive root ``w = 2 G_m tan(delta) / (b + sqrt(b^2 - 4 I_m sin(delta) G_m
    tan(delta)))``, ``b = J_m v / R`` (the branch that continues ``G_m tan(delta) R / (J_m v)``
    of the gyroscopic turn). Below the speed where the root stops being real no yaw rate
    needs that lean: ``inf`` is returned. For ``0 < lean < pi/2`` and ``v > 0``.
    """
    Gm, Im, Jm = reduced_coefficients_k(pc)
    b = Jm * v / pc[P_R]
    sl, cl = sincos_k(lean)
    gt = Gm * sl / cl
    disc = b * b - 4.0 * Im * sl * gt
    root = 2.0 * gt / (b + np.sqrt(np.maximum(disc, 0.0)))
    return where(disc >= 0.0, root, np.inf + 0.0 * root)


@kernel
def turn_radius_k(pc, v, w_max, lean_max):
    """Tightest steady turning radius [m] at speed ``v`` [m/s]: ``rho = v / w``, with the yaw
    rate ``w = min(w_max, steady_turn_rate_k(v, lean_max))`` (the guidance's rate limit and the
    steady-turn lean the law may ask for)."""
    return v / np.minimum(w_max, steady_turn_rate_k(pc, v, lean_max))


@kernel
def speed_for_radius_k(pc, rho, w_max, lean_max):
    """Highest speed [m/s] whose tightest steady turn (:func:`turn_radius_k`) has radius
    ``rho`` [m]: the inverse of ``turn_radius_k`` in ``v``.

    With ``v = rho w`` the steady-turn relation gives ``w^2 = G_m tan(delta) / (J_m rho / R -
    I_m sin(delta))`` at the lean limit ``delta = lean_max`` (no limit from the lean when the
    denominator is not positive); the rate limit caps ``w`` at ``w_max``.
    """
    Gm, Im, Jm = reduced_coefficients_k(pc)
    sl, cl = sincos_k(lean_max)
    den = Jm * rho / pc[P_R] - Im * sl
    w_lean = np.sqrt(Gm * (sl / cl) / np.maximum(den, 1e-300))
    w = where(den > 0.0, np.minimum(w_lean, w_max), w_max + 0.0 * den)
    return rho * w


@kernel
def turn_plan_speed_k(pc, lat, psi, tol, margin, w_max, lean_max):
    """Speed [m/s] at which the turn onto the line overshoots it by at most ``tol`` [m].

    ``lat`` is the signed cross-track offset, ``psi = alpha - phi_t`` the heading relative to
    the line's direction of travel. Turning onto the line's heading at radius ``rho`` (the
    short way round, through ``|psi|``) moves the contact point sideways by ``rho (1 - cos
    psi)`` in the direction ``sign(sin psi)`` it is heading. Towards the line (``lat sin psi
    < 0``) the room is ``|lat| + tol``; away from it, ``tol`` (the excursion the turn back may
    add). The radius allowed, ``room / (1 - cos psi)``, is reduced by ``margin`` (the lean loop
    reaches the steady turn only after a transient) and turned into a speed with
    :func:`speed_for_radius_k`.
    """
    sp, cp = sincos_k(psi)
    towards = lat * sp < 0.0
    room = where(towards, np.abs(lat), 0.0 * lat) + tol
    one_m_cos = np.maximum(1.0 - cp, 1e-12)
    return speed_for_radius_k(pc, margin * room / one_m_cos, w_max, lean_max)


@kernel
def improved_inputs_k(s, pc, g, x1, y1, x2, y2, sd, latch, dist_extra, plan_g):
    """Improved law: follow the line P1 -> P2 towards P2 (``sd = +1``) or the same line
    travelled backwards (``sd = -1``), with the lean loop inside.

    Returns ``(ua, ug, err, s_t)``: the commands, the raw heading error (for the
    turn-direction latch) and the along-track position past P2 in the travel direction.
    ``latch`` (+1/-1) fixes the turning direction while the heading error is within
    ``latch_band`` of pi; ``dist_extra`` is path length still to go after P2 (route).
    ``plan_g = (plan, tol, margin, look_min, join_band, v_slow, join_zone, join_turn)``
    (the fields of :class:`~gyrover.control.line.ImprovedLineGains` from ``turn_planning``
    on): ``plan > 0`` turns on turn planning (line and route laws, docs/controllers.md,
    "Planned turns"). The speed is then limited by :func:`turn_plan_speed_k` (overshoot
    ``tol``, radius fraction ``margin``); in the joining zone, ``tol + join_band`` to
    ``join_zone`` off the line, the lookahead is ``look_min`` and a turn of ``join_turn`` or
    more runs at ``v_slow``, which is also the lowest speed. ``plan = 0`` (:data:`NO_PLAN`)
    is the law without it: the position law, and the line law before issue 15.
    """
    ua_max, ug_max = g[G_ALPHA_DOT_MAX], g[G_GAMMA_DOT_MAX]
    v_cruise, v_min, slow_radius = g[G_V_CRUISE], g[G_V_MIN], g[G_SLOW_RADIUS]
    look, k_h, w_max, lean_max = g[G_LOOKAHEAD], g[G_K_HEADING], g[G_TURN_RATE_MAX], g[G_LEAN_MAX]
    wn, zeta = g[G_LEAN_BANDWIDTH], g[G_LEAN_DAMPING]
    band, auth = g[G_LATCH_BAND], g[G_AUTHORITY]
    plan, tol, margin, look_min, join_band, v_slow, join_zone, join_turn, j_frac, j_res = plan_g
    R = pc[P_R]
    Gm, Im, Jm = reduced_coefficients_k(pc)
    x, y, alpha, beta, beta_dot = s[SX], s[SY], s[SA], s[SB], s[SBD]
    s_al, lat, phi, L = segment_frame_k(x, y, x1, y1, x2, y2)
    phi_t = where(sd > 0.0, phi, phi + np.pi)
    s_t = sd * s_al
    lat_t = sd * lat
    on = plan > 0.0
    # planned turns, near the line (within join_zone): a short lookahead (steep approach)
    # once more than tol + join_band off the line
    zone = (np.minimum(np.maximum((np.abs(lat_t) - tol) / join_band, 0.0), 1.0)
            * (1.0 - np.minimum(np.maximum((np.abs(lat_t) - join_zone) / join_band, 0.0),
                                1.0)))
    look = where(on, look - (look - look_min) * zone, look)
    # line-of-sight guidance: aim at the point `look` ahead on the line, or, once the
    # goal is nearer than that, at the goal itself (the lookahead shrinks to the
    # distance to go, down to look / 4)
    look_eff = np.minimum(np.maximum(-s_t, 0.25 * look), look)
    shrinking = (-s_t < look) & (-s_t > 0.25 * look)
    # planned turns, short lines: in the zone the aim point is no further along than
    # j_frac * L - j_res from the segment's start (behind the robot if need be), so the
    # join keeps the along-track travel short on a short line.
    # Only for the first join (travelling P1 -> P2, fading out over `look` past
    # j_frac * L), not on the shuttle through P2.
    u = s_t + L
    a_cap = j_frac * L - j_res - u
    w_cap = zone * np.minimum(np.maximum(1.0 - (u - j_frac * L) / look, 0.0), 1.0)
    capped = on & (j_frac > 0.0) & (sd > 0.0) & (a_cap < look_eff) & (w_cap > 0.0)
    aim = where(capped, look_eff + w_cap * (a_cap - look_eff), look_eff)
    # (atan where not capped: the law without it, bit for bit)
    alpha_d = phi_t - where(capped, atan2_k(lat_t, aim), atan_k(lat_t / look_eff))
    err = wrap_k(alpha_d - alpha)
    flip = (np.abs(err) >= np.pi - band) & (err * latch < 0.0)
    err_eff = where(flip, err + 2.0 * np.pi * latch, err)
    # speed: ramps with the distance still to go; planned turns: no faster than the turn
    # onto the line allows (turn_plan_speed_k), and slow while turning in the zone
    dist = hypot_k(x - x2, y - y2) + dist_extra
    v_sched = v_min + (v_cruise - v_min) * np.minimum(dist / slow_radius, 1.0)
    psi = wrap_k(alpha - phi_t)
    v_turn = turn_plan_speed_k(pc, lat_t, psi, tol, margin, w_max, lean_max)
    c_err = cos_k(err)
    turning = np.minimum((1.0 - c_err) / (1.0 - cos_k(join_turn)), 1.0)
    v_join = v_cruise - (v_cruise - v_slow) * zone * turning
    v_floor = where(on, v_slow, v_min)
    v_plan = np.maximum(np.minimum(np.minimum(v_sched, v_turn), v_join), v_floor)
    v_sched = where(on, v_plan, v_sched)
    # and drops when the heading is wrong; then at least the speed the lean needs for
    # authority (|sin lean| grows -> faster)
    align = 0.5 * (1.0 + c_err)
    v = v_floor + (v_sched - v_floor) * align * align
    ug = v / R
    lean = beta - HALF_PI
    s_lean, c_lean = sincos_k(lean)
    ug_lean = np.abs(Gm * s_lean) / (Jm * c_lean * auth * ua_max)
    ug = np.minimum(np.maximum(ug, ug_lean), ug_max)
    v = R * ug
    # feed-forward: rate of alpha_d along the motion
    s_h, c_h = sincos_k(alpha - phi_t)
    lat_dot = v * s_h
    look_dot = where(shrinking, -v * c_h, 0.0 * v)
    aim_dot = where(capped, -w_cap * v * c_h, look_dot)
    w_ff = -(aim * lat_dot - lat_t * aim_dot) / (aim * aim + lat_t * lat_t)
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
    gx, gy = ref[RF_GOAL_X], ref[RF_GOAL_Y]
    e = hypot_k(gx - s[SX], gy - s[SY])
    far = e > 1e-9
    cs[C_X1] = where(far, s[SX], gx - cos_k(s[SA]))
    cs[C_Y1] = where(far, s[SY], gy - sin_k(s[SA]))
    cs[C_DIR] = 1.0 + 0.0 * s[SX]
    ua, ug, err, s_t = improved_inputs_k(s, pc, g, cs[C_X1], cs[C_Y1], gx, gy, cs[C_DIR],
                                         1.0 + 0.0 * s[SX], 0.0, NO_PLAN)
    cs[C_LATCH] = where(err >= 0.0, 1.0, -1.0)


@kernel
def _improved_law(t, s, pc, g, ref, cs, u):
    ua, ug, err, s_t = improved_inputs_k(s, pc, g, cs[C_X1], cs[C_Y1], ref[RF_GOAL_X],
                                         ref[RF_GOAL_Y], cs[C_DIR], cs[C_LATCH], 0.0, NO_PLAN)
    u[UA] = ua
    u[UG] = ug
    cs[C_LATCH] = update_latch_k(err, cs[C_LATCH], g[G_LATCH_BAND])
    # past the goal by more than `overshoot`: turn back along the same line
    cs[C_DIR] = where(s_t > g[G_OVERSHOOT], -cs[C_DIR], cs[C_DIR])


IMPROVED = Controller(
    task="position", name="improved", plant="velocity", gains=ImprovedGains,
    law=_improved_law, init=_improved_init, n_memory=4,
    describe="line-of-sight guidance through the goal + lean-inversion loop, shuttles "
             "through the goal after reaching it (docs/controllers.md)",
    extra={"stateful": True},
    lanes=True,
)
