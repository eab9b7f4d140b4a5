"""Names and positions of the full robot's parameters, coordinates and torques.

The order of :data:`PARAM_SYMBOLS` is the order of the kernels' flat parameter vector
``p``; :mod:`gyrover.full.derivation` builds its symbols from these names, and the
generated :mod:`gyrover.full.kernels` read ``p`` through the ``FP_*`` indices. Kept apart
from the derivation so that running the robot does not import sympy.
"""

from __future__ import annotations

__all__ = ["PARAM_SYMBOLS", "PARAM_INDEX", "Q_NAMES", "U_NAMES", "TAU_NAMES"]

#: Order of the parameters in the kernels' flat parameter vector.
PARAM_SYMBOLS: tuple[str, ...] = (
    "m_w", "R", "Ix_w", "Iz_w", "m_i", "l_i", "Ix_i", "Iz_i",
    "m_f", "l_f", "Ix_f", "Iz_f", "g", "c_yaw",
)
#: Position of each parameter in that vector; the generated kernels read ``p`` through
#: the names ``FP_<SYMBOL>`` below (``FP_M_W = PARAM_INDEX["m_w"]``, ...).
PARAM_INDEX: dict[str, int] = {n: i for i, n in enumerate(PARAM_SYMBOLS)}
FP_M_W, FP_R, FP_IX_W, FP_IZ_W = (PARAM_INDEX[n] for n in ("m_w", "R", "Ix_w", "Iz_w"))
FP_M_I, FP_L_I, FP_IX_I, FP_IZ_I = (PARAM_INDEX[n] for n in ("m_i", "l_i", "Ix_i", "Iz_i"))
FP_M_F, FP_L_F, FP_IX_F, FP_IZ_F = (PARAM_INDEX[n] for n in ("m_f", "l_f", "Ix_f", "Iz_f"))
FP_G, FP_C_YAW = PARAM_INDEX["g"], PARAM_INDEX["c_yaw"]
Q_NAMES: tuple[str, ...] = ("alpha", "beta", "gamma", "theta", "beta_a", "gamma_a")
U_NAMES: tuple[str, ...] = tuple(n + "_dot" for n in Q_NAMES)
TAU_NAMES: tuple[str, ...] = ("tau_d", "tau_t", "tau_s")
