"""LQR balance baseline on the linearised disk: controller ``balance/lqr``.

Specification
-------------
Plant: the torque model of eq. (1). Design model: :func:`gyrover.linearize`
(:func:`gyrover.control.linear.linear_model`)
about the steady motion with steering rate ``alpha_dot_ref`` and wheel rate
``gamma_dot_ref`` (the lean ``beta_ref`` follows from the steady-turn relation, eq. 15
with beta_ddot = 0; straight rolling, ``alpha_dot_ref = 0``: ``beta_ref = pi/2``), on
the reduced state ``x = (beta, alpha_dot, beta_dot, gamma_dot)``. The law is

    u = -K (x - x_ref),   x_ref = (beta_ref, alpha_dot_ref, 0, gamma_dot_ref)

with K minimising ``J = int x~^T Q x~ + u^T R u dt`` for the linearisation,
``Q = diag(q_beta, q_alpha_dot, q_beta_dot, q_gamma_dot)``, ``R = diag(r_u1, r_u2)``,
designed by :func:`gyrover.numerics.lqr.lqr` (the same bits on every CPU, checked;
``tests/test_lqr.py`` compares it with ``control.lqr``).

What it optimises, against Prop. 1. LQR keeps the wheel rolling at ``gamma_dot_ref``:
the lean is controllable only through the gyroscopic coupling (``J_m sin b ad gd`` in
eq. 6), which vanishes with gamma_dot, so a linear regulator about rest does not exist
(the lean is uncontrollable at gamma_dot = 0; ``tests/test_linearize.py``). Prop. 1 is
no optimal control: it makes the lean error obey ``e''' = -(3e + 5e' + 3e'')`` exactly
(feedback linearisation through eq. 7) and drives alpha_dot, hence gamma_dot, to 0: the
wheel stops.

Design parameters: the gains are designed for the *nominal* robot (:class:`Params`
defaults), like a gain table computed off-line; a scenario that changes m, R, I_x, I_z
runs the nominal-design K on a different plant (use :func:`lqr_gain_vector` with the
plant's parameters to design for it).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, computed_field

from .._jit import kernel
from .._store import stored_arrays
from ..model import SAD, SB, SBD, SGD, SX, UA, UG
from ..numerics.lqr import lqr
from ..params import PHYS_NAMES, Params
from .base import C_UNUSED, Controller

__all__ = ["LQRGains", "lqr_design", "lqr_gain_vector", "LQR"]

_N_DESIGN = 8  # design fields of LQRGains, then K (8, row-major 2 x 4) and x_ref (4)


def lqr_design(params: Params, alpha_dot_ref: float, gamma_dot_ref: float,
               Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K (2, 4), x_ref (4,)) of the LQR about the steady motion (module docstring).

    Raises :class:`gyrover.numerics.lqr.LQRDesignError` (a ``ValueError``) when no
    stabilising gain exists (e.g. gamma_dot_ref = 0: the lean is then uncontrollable).
    """
    from .linear import linear_model

    A, B, _, _, op = linear_model(params, beta=None, alpha_dot=alpha_dot_ref,
                                  gamma_dot=gamma_dot_ref)
    K = lqr(A, B, Q, R, what=f"the disk's LQR at alpha_dot_ref = {alpha_dot_ref:g}, "
                             f"gamma_dot_ref = {gamma_dot_ref:g} rad/s").K
    return K, np.array([op["beta"], op["alpha_dot"], 0.0, op["gamma_dot"]])


class LQRGains(BaseModel):
    """Weights and operating point of the LQR baseline; K is computed from them."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    q_beta: float = Field(100.0, gt=0, allow_inf_nan=False, description="LQR weight on beta")
    q_alpha_dot: float = Field(1.0, gt=0, allow_inf_nan=False,
                               description="LQR weight on alpha_dot")
    q_beta_dot: float = Field(1.0, gt=0, allow_inf_nan=False,
                              description="LQR weight on beta_dot")
    q_gamma_dot: float = Field(1.0, gt=0, allow_inf_nan=False,
                               description="LQR weight on gamma_dot")
    r_u1: float = Field(1.0, gt=0, allow_inf_nan=False, description="LQR weight on u1^2")
    r_u2: float = Field(1.0, gt=0, allow_inf_nan=False, description="LQR weight on u2^2")
    alpha_dot_ref: float = Field(0.0, allow_inf_nan=False,
                                 description="steering rate of the design motion [rad/s]")
    gamma_dot_ref: float = Field(10.0, allow_inf_nan=False,
                                 description="wheel rate of the design motion [rad/s]")

    @computed_field  # type: ignore[prop-decorator]
    @property
    def design(self) -> list[float]:
        """K (row-major, 2 x 4) and x_ref, designed for the nominal :class:`Params`."""
        return _design_vector(self, Params()).tolist()


def _design_vector(g: LQRGains, params: Params) -> np.ndarray:
    key = tuple(float(getattr(g, k)) for k in LQRGains.model_fields)
    return _design_cached(key, tuple(params.as_array())).copy()


@lru_cache(maxsize=64)
def _design_cached(key: tuple, phys: tuple) -> np.ndarray:
    # on disk too (gyrover._store): the design needs the symbolic model (sympy), seconds
    # per process, and the CLI and each test worker are fresh processes
    qb, qa, qbd, qg, r1, r2, ad_ref, gd_ref = key

    def design() -> tuple[np.ndarray]:
        p = Params(**dict(zip(PHYS_NAMES, phys, strict=True)))
        K, xr = lqr_design(p, ad_ref, gd_ref, np.diag([qb, qa, qbd, qg]), np.diag([r1, r2]))
        return (np.concatenate([K.ravel(), xr]),)

    text = " ".join(float(v).hex() for v in (*key, *phys))  # exact: the floats' bits
    (v,) = stored_arrays("lqr", text, design)
    return v


def lqr_gain_vector(gains: LQRGains | None = None, params: Params | None = None) -> np.ndarray:
    """The law's gain vector with K designed for ``params`` (pass as ``gains=`` to simulate)."""
    g = gains or LQRGains()
    fields = [float(getattr(g, k)) for k in LQRGains.model_fields]
    return np.concatenate([fields, _design_vector(g, params or Params())])


#: Gain vector of the law: the design fields, then K row-major (row u1, row u2; columns
#: beta, alpha_dot, beta_dot, gamma_dot), then x_ref in the same column order.
G_K1_B, G_K1_AD, G_K1_BD, G_K1_GD = range(_N_DESIGN, _N_DESIGN + 4)
G_K2_B, G_K2_AD, G_K2_BD, G_K2_GD = range(_N_DESIGN + 4, _N_DESIGN + 8)
G_XR_B, G_XR_AD, G_XR_BD, G_XR_GD = range(_N_DESIGN + 8, _N_DESIGN + 12)


@kernel
def _law(t, s, pc, g, ref, cs, u):
    d0 = s[SB] - g[G_XR_B]
    d1 = s[SAD] - g[G_XR_AD]
    d2 = s[SBD] - g[G_XR_BD]
    d3 = s[SGD] - g[G_XR_GD]
    u[UA] = -(g[G_K1_B] * d0 + g[G_K1_AD] * d1 + g[G_K1_BD] * d2 + g[G_K1_GD] * d3)
    u[UG] = -(g[G_K2_B] * d0 + g[G_K2_AD] * d1 + g[G_K2_BD] * d2 + g[G_K2_GD] * d3)


@kernel
def _init(s, pc, g, ref, cs):
    cs[C_UNUSED] = 0.0 * s[SX]


class _LQRController(Controller):
    """Controller whose gain vector is the design fields followed by K and x_ref."""

    def gain_vector(self, gains: BaseModel | None = None) -> np.ndarray:
        g = gains if gains is not None else self.gains()
        d = g.model_dump()
        return np.array([float(d[k]) for k in LQRGains.model_fields] + list(d["design"]))


assert _N_DESIGN == len(LQRGains.model_fields)
LQR = _LQRController(
    task="balance",
    name="lqr",
    plant="torque",
    gains=LQRGains,
    law=_law,
    init=_init,
    n_memory=1,
    describe="LQR about rolling at gamma_dot_ref (baseline; keeps rolling)",
)
