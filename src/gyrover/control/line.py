"""Line tracking, paper Sec. 6 (Proposition 3) and Sec. 7.3.

Plant: the velocity-command model of eq. (18), as in :mod:`gyrover.control.position`.
The task reference is ``ref = [x1, y1, x2, y2]``: the line from P1 (the paper's origin)
to the second point P2; the goal is P2 (the state ``[beta - pi/2, beta_dot, e, d]`` is
to be driven to zero, ``e`` the distance to the line and ``d`` the distance to P2).

Controllers registered here (task ``"line"``):

``paper``
    Proposition 3 as published, eqs. (25)-(27), with ``Sgn`` (eq. 21), ``Theta``
    (eq. 26) and ``u_k`` of eq. (22)::

        S       = sin(phi - alpha) sin(phi - theta)
        u_alpha = -k3 Sgn(S) Sgn(sigma),           sigma = beta - pi/2 + beta_dot
        u_gamma = -(f2 + u_k) Sgn(S),              f2 = k5 Theta(p Sgn(S))

    (the paper writes ``u_r`` for ``u_gamma`` in eq. 25 and in ``d d' = p R u_gamma``).
``paper-tanh``
    The Sec. 7.2 substitution: ``Sgn -> Tanh`` (eq. 30, slope k6) and ``Theta -> Uanh``
    (eq. 31, slope k7).
``improved``
    Line-of-sight guidance along the line towards P2 with a speed schedule, and the
    inner lean loop of :func:`gyrover.control.position.lean_steering_k`; after P2 is
    reached it shuttles back and forth through P2 along the line. Turns onto the line
    are planned (issue 15): the speed is chosen from the heading and the distance to the
    line so that the steady turning radius (:func:`gyrover.control.position.turn_radius_k`)
    keeps the overshoot within ``cross_tolerance`` (gains :class:`ImprovedLineGains`; see
    ``docs/controllers.md``, "Planned turns").
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from .._jit import kernel, where
from ..elementary import sin_k
from ..layout import field_index
from ..model import SA, SB, SBD, SX, SY, UA, UG
from .base import C_UNUSED, Controller
from .geometry import line_error_k
from .position import (
    G_LATCH_BAND,
    G_OVERSHOOT,
    HALF_PI,
    ImprovedGains,
    improved_inputs_k,
    paper_uk_k,
    sat_k,
    sgn_k,
    step_k,
    tanh_k,
    uanh_k,
    update_latch_k,
)

__all__ = [
    "PaperLineGains",
    "ImprovedLineGains",
    "PaperTanhLineGains",
    "paper_line_inputs_k",
    "PAPER",
    "PAPER_TANH",
    "IMPROVED",
]


class PaperLineGains(BaseModel):
    """Gains of Proposition 3 (eqs. 25-27) and the actuator limits."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    k3: float = Field(2.5, allow_inf_nan=False,
                      description="steering-rate magnitude [rad/s]; 2 < k3 < alpha_dot_max")
    k5: float = Field(5.0, allow_inf_nan=False,
                      description="wheel-rate magnitude f2 [rad/s]; 0 < k5 < gamma_dot_max")
    alpha_dot_max: float = Field(4.0, gt=0, allow_inf_nan=False,
                                 description="steering-rate limit |u_alpha| [rad/s]")
    gamma_dot_max: float = Field(20.0, gt=0, allow_inf_nan=False,
                                 description="wheel-rate limit |u_gamma| [rad/s]")

    @model_validator(mode="after")
    def _paper_constraints(self):
        if not self.k3 > 2.0:
            raise ValueError(f"k3 must be > 2 (Prop. 3 via eq. 22), got {self.k3}")
        if not self.k3 < self.alpha_dot_max:
            raise ValueError(f"k3 must be < alpha_dot_max = {self.alpha_dot_max} (Prop. 3), got "
                             f"{self.k3}: lower k3 or raise alpha_dot_max above it")
        if not 0.0 < self.k5 < self.gamma_dot_max:
            raise ValueError(
                f"k5 must satisfy 0 < k5 < gamma_dot_max = {self.gamma_dot_max}, got {self.k5}"
            )
        return self


class PaperTanhLineGains(PaperLineGains):
    """Gains of the Sec. 7.2 variant of Prop. 3: Tanh (eq. 30, k6) and Uanh (eq. 31, k7)."""

    k6: float = Field(10.0, gt=0, allow_inf_nan=False, description="slope of Tanh, eq. (30)")
    k7: float = Field(10.0, gt=0, allow_inf_nan=False, description="slope of Uanh, eq. (31)")


#: Gain indices of the published laws (the Tanh variant extends the Sgn one's layout).
GP = field_index(PaperTanhLineGains, base=PaperLineGains)
GP_K3, GP_K5, GP_K6, GP_K7 = GP["k3"], GP["k5"], GP["k6"], GP["k7"]
GP_ALPHA_DOT_MAX, GP_GAMMA_DOT_MAX = GP["alpha_dot_max"], GP["gamma_dot_max"]
#: Reference of the line task: the line's first point P1 and its second point P2 (the
#: goal) [m].
RF_X1, RF_Y1, RF_X2, RF_Y2 = 0, 1, 2, 3
N_REF = 4


@kernel
def _paper_terms(s, x1, y1, x2, y2):
    r, theta, phi, n, e, d, chi, p = line_error_k(s[SX], s[SY], s[SA], x1, y1, x2, y2)
    S = sin_k(phi - s[SA]) * sin_k(phi - theta)
    sig = s[SB] - HALF_PI + s[SBD]
    return S, sig, p


@kernel
def paper_line_inputs_k(s, pc, g, x1, y1, x2, y2):
    """(u_alpha, u_gamma) of Prop. 3, eq. (25), for the line P1 -> P2, saturated."""
    k3, k5 = g[GP_K3], g[GP_K5]
    S, sig, p = _paper_terms(s, x1, y1, x2, y2)
    sw = sgn_k(S)
    uk = paper_uk_k(pc, s[SB], sig, k3)
    f2 = k5 * step_k(p * sw)
    return (sat_k(-k3 * sw * sgn_k(sig), g[GP_ALPHA_DOT_MAX]),
            sat_k(-(f2 + uk) * sw, g[GP_GAMMA_DOT_MAX]))


@kernel
def _paper_law(t, s, pc, g, ref, cs, u):
    ua, ug = paper_line_inputs_k(s, pc, g, ref[RF_X1], ref[RF_Y1], ref[RF_X2], ref[RF_Y2])
    u[UA] = ua
    u[UG] = ug


@kernel
def _paper_tanh_law(t, s, pc, g, ref, cs, u):
    k3, k5, k6, k7 = g[GP_K3], g[GP_K5], g[GP_K6], g[GP_K7]
    S, sig, p = _paper_terms(s, ref[RF_X1], ref[RF_Y1], ref[RF_X2], ref[RF_Y2])
    sw = tanh_k(S, k6)
    uk = paper_uk_k(pc, s[SB], sig, k3)
    f2 = k5 * uanh_k(p * sw, k7)
    u[UA] = sat_k(-k3 * sw * tanh_k(sig, k6), g[GP_ALPHA_DOT_MAX])
    u[UG] = sat_k(-(f2 + uk) * sw, g[GP_GAMMA_DOT_MAX])


@kernel
def _no_init(s, pc, g, ref, cs):
    cs[C_UNUSED] = 0.0 * s[SX]


PAPER = Controller(
    task="line", name="paper", plant="velocity", gains=PaperLineGains,
    law=_paper_law, init=_no_init, n_memory=1,
    describe="Prop. 3 as published (eqs. 25-27, Sgn/Theta), velocity plant eq. (18)",
    lanes=True,
)
PAPER_TANH = Controller(
    task="line", name="paper-tanh", plant="velocity", gains=PaperTanhLineGains,
    law=_paper_tanh_law, init=_no_init, n_memory=1,
    describe="Prop. 3 with Tanh (eq. 30, k6) and Uanh (eq. 31, k7), Sec. 7.2",
    lanes=True,
)


class ImprovedLineGains(ImprovedGains):
    """Gains of the improved line (and route) law: those of
    :class:`~gyrover.control.position.ImprovedGains` plus turn planning (issue 15, see
    ``docs/controllers.md``, "Planned turns")."""

    turn_planning: bool = Field(
        True, description="plan the turn onto the line: slow down so that the turning radius "
                          "keeps the overshoot within cross_tolerance (false: the law before "
                          "issue 15)")
    cross_tolerance: float = Field(0.05, gt=0, allow_inf_nan=False,
                                   description="overshoot of the line a planned turn may make [m]")
    turn_margin: float = Field(0.6, gt=0, le=1.0, allow_inf_nan=False,
                               description="fraction of the tightest steady turning radius a "
                                           "planned turn counts on")
    lookahead_min: float = Field(0.15, gt=0, allow_inf_nan=False,
                                 description="lookahead in the joining zone (a steep approach) "
                                             "[m]")
    join_band: float = Field(0.2, gt=0, allow_inf_nan=False,
                             description="width of the ramps at the edges of the joining zone "
                                         "[m]")
    v_turn_min: float = Field(0.2, gt=0, allow_inf_nan=False,
                              description="lowest speed of a planned turn [m/s] (v_min still "
                                          "applies near the goal)")
    join_zone: float = Field(1.2, gt=0, allow_inf_nan=False,
                             description="the joining zone: from cross_tolerance + join_band "
                                         "to join_zone off the line [m]")
    join_turn: float = Field(0.5, gt=0, le=np.pi, allow_inf_nan=False,
                             description="heading error from which a turn in the joining zone "
                                         "runs at v_turn_min [rad]")

    join_fraction: float = Field(0.2, ge=0, le=1.0, allow_inf_nan=False,
                                 description="in the joining zone, aim no further along the "
                                             "line than join_fraction * length - join_reserve "
                                             "from its start (0: no such limit)")
    join_reserve: float = Field(0.2, ge=0, allow_inf_nan=False,
                                description="along-track travel a join is allowed for after "
                                            "its aim point [m]")

    @model_validator(mode="after")
    def _plan_consistent(self):
        if not self.v_turn_min < self.v_cruise:
            raise ValueError(f"v_turn_min ({self.v_turn_min}) must be < v_cruise "
                             f"({self.v_cruise})")
        if not self.join_zone > self.cross_tolerance + self.join_band:
            raise ValueError(f"join_zone ({self.join_zone}) must exceed cross_tolerance + "
                             f"join_band ({self.cross_tolerance + self.join_band})")
        if not self.lookahead_min <= self.lookahead:
            raise ValueError(f"lookahead_min ({self.lookahead_min}) must be <= lookahead "
                             f"({self.lookahead})")
        return self


#: Gain indices of the improved line law: :class:`ImprovedGains`' (the names ``G_*`` of
#: :mod:`gyrover.control.position`, at the same positions) and the turn planning.
GL = field_index(ImprovedLineGains, base=ImprovedGains)
GL_TURN_PLANNING, GL_CROSS_TOLERANCE, GL_TURN_MARGIN = (
    GL["turn_planning"], GL["cross_tolerance"], GL["turn_margin"])
GL_LOOKAHEAD_MIN, GL_JOIN_BAND, GL_V_TURN_MIN = (
    GL["lookahead_min"], GL["join_band"], GL["v_turn_min"])
GL_JOIN_ZONE, GL_JOIN_TURN = GL["join_zone"], GL["join_turn"]
GL_JOIN_FRACTION, GL_JOIN_RESERVE = GL["join_fraction"], GL["join_reserve"]
#: Memory of the improved line law: direction of travel (+1 towards P2), turn latch.
C_DIR, C_LATCH = 0, 1


@kernel
def plan_gains_k(g):
    """``plan_g`` of :func:`~gyrover.control.position.improved_inputs_k`: the turn-planning
    entries of an :class:`ImprovedLineGains` gain vector."""
    return (g[GL_TURN_PLANNING], g[GL_CROSS_TOLERANCE], g[GL_TURN_MARGIN],
            g[GL_LOOKAHEAD_MIN], g[GL_JOIN_BAND], g[GL_V_TURN_MIN], g[GL_JOIN_ZONE],
            g[GL_JOIN_TURN], g[GL_JOIN_FRACTION], g[GL_JOIN_RESERVE])


@kernel
def _improved_init(s, pc, g, ref, cs):
    cs[C_DIR] = 1.0 + 0.0 * s[SX]
    ua, ug, err, s_t = improved_inputs_k(s, pc, g, ref[RF_X1], ref[RF_Y1], ref[RF_X2],
                                         ref[RF_Y2], cs[C_DIR], 1.0 + 0.0 * s[SX], 0.0,
                                         plan_gains_k(g))
    cs[C_LATCH] = where(err >= 0.0, 1.0, -1.0)


@kernel
def _improved_law(t, s, pc, g, ref, cs, u):
    ua, ug, err, s_t = improved_inputs_k(s, pc, g, ref[RF_X1], ref[RF_Y1], ref[RF_X2],
                                         ref[RF_Y2], cs[C_DIR], cs[C_LATCH], 0.0,
                                         plan_gains_k(g))
    u[UA] = ua
    u[UG] = ug
    cs[C_LATCH] = update_latch_k(err, cs[C_LATCH], g[G_LATCH_BAND])
    # past P2 by more than `overshoot` (in the travel direction): travel the line back
    cs[C_DIR] = where(s_t > g[G_OVERSHOOT], -cs[C_DIR], cs[C_DIR])


IMPROVED = Controller(
    task="line", name="improved", plant="velocity", gains=ImprovedLineGains,
    law=_improved_law, init=_improved_init, n_memory=2,
    describe="line-of-sight guidance along the line to P2 with planned turns + "
             "lean-inversion loop, shuttles through P2 after reaching it "
             "(docs/controllers.md)",
    extra={"stateful": True},
    lanes=True,
)
