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
    reached it shuttles back and forth through P2 along the line (see
    ``docs/controllers.md``).
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .._jit import kernel, where
from ..elementary import sin_k
from .base import Controller
from .geometry import line_error_k
from .position import (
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
            raise ValueError(f"k3 must be < alpha_dot_max = {self.alpha_dot_max}, got {self.k3}")
        if not 0.0 < self.k5 < self.gamma_dot_max:
            raise ValueError(
                f"k5 must satisfy 0 < k5 < gamma_dot_max = {self.gamma_dot_max}, got {self.k5}"
            )
        return self


class PaperTanhLineGains(PaperLineGains):
    """Gains of the Sec. 7.2 variant of Prop. 3: Tanh (eq. 30, k6) and Uanh (eq. 31, k7)."""

    k6: float = Field(10.0, gt=0, allow_inf_nan=False, description="slope of Tanh, eq. (30)")
    k7: float = Field(10.0, gt=0, allow_inf_nan=False, description="slope of Uanh, eq. (31)")


@kernel
def _paper_terms(s, x1, y1, x2, y2):
    r, theta, phi, n, e, d, chi, p = line_error_k(s[0], s[1], s[2], x1, y1, x2, y2)
    S = sin_k(phi - s[2]) * sin_k(phi - theta)
    sig = s[3] - HALF_PI + s[6]
    return S, sig, p


@kernel
def paper_line_inputs_k(s, pc, g, x1, y1, x2, y2):
    """(u_alpha, u_gamma) of Prop. 3, eq. (25), for the line P1 -> P2, saturated."""
    k3, k5 = g[0], g[1]
    S, sig, p = _paper_terms(s, x1, y1, x2, y2)
    sw = sgn_k(S)
    uk = paper_uk_k(pc, s[3], sig, k3)
    f2 = k5 * step_k(p * sw)
    return sat_k(-k3 * sw * sgn_k(sig), g[2]), sat_k(-(f2 + uk) * sw, g[3])


@kernel
def _paper_law(t, s, pc, g, ref, cs, u):
    ua, ug = paper_line_inputs_k(s, pc, g, ref[0], ref[1], ref[2], ref[3])
    u[0] = ua
    u[1] = ug


@kernel
def _paper_tanh_law(t, s, pc, g, ref, cs, u):
    k3, k5, k6, k7 = g[0], g[1], g[4], g[5]
    S, sig, p = _paper_terms(s, ref[0], ref[1], ref[2], ref[3])
    sw = tanh_k(S, k6)
    uk = paper_uk_k(pc, s[3], sig, k3)
    f2 = k5 * uanh_k(p * sw, k7)
    u[0] = sat_k(-k3 * sw * tanh_k(sig, k6), g[2])
    u[1] = sat_k(-(f2 + uk) * sw, g[3])


@kernel
def _no_init(s, pc, g, ref, cs):
    cs[0] = 0.0 * s[0]


PAPER = Controller(
    task="line", name="paper", plant="velocity", gains=PaperLineGains,
    law=_paper_law, init=_no_init, n_memory=1,
    describe="Prop. 3 as published (eqs. 25-27, Sgn/Theta), velocity plant eq. (18)",
)
PAPER_TANH = Controller(
    task="line", name="paper-tanh", plant="velocity", gains=PaperTanhLineGains,
    law=_paper_tanh_law, init=_no_init, n_memory=1,
    describe="Prop. 3 with Tanh (eq. 30, k6) and Uanh (eq. 31, k7), Sec. 7.2",
)


@kernel
def _improved_init(s, pc, g, ref, cs):
    cs[0] = 1.0 + 0.0 * s[0]
    ua, ug, err, s_t = improved_inputs_k(s, pc, g, ref[0], ref[1], ref[2], ref[3], cs[0],
                                         1.0 + 0.0 * s[0], 0.0)
    cs[1] = where(err >= 0.0, 1.0, -1.0)


@kernel
def _improved_law(t, s, pc, g, ref, cs, u):
    ua, ug, err, s_t = improved_inputs_k(s, pc, g, ref[0], ref[1], ref[2], ref[3], cs[0],
                                         cs[1], 0.0)
    u[0] = ua
    u[1] = ug
    cs[1] = update_latch_k(err, cs[1], g[12])
    # past P2 by more than `overshoot` (in the travel direction): travel the line back
    cs[0] = where(s_t > g[11], -cs[0], cs[0])


IMPROVED = Controller(
    task="line", name="improved", plant="velocity", gains=ImprovedGains,
    law=_improved_law, init=_improved_init, n_memory=2,
    describe="line-of-sight guidance along the line to P2 + lean-inversion loop, "
             "shuttles through P2 after reaching it (docs/controllers.md)",
    extra={"stateful": True},
)
