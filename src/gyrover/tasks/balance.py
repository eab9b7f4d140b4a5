"""Balance (paper Sec. 4, Sec. 7.1): stand up, beta -> pi/2, the rates -> 0.

Start: the default is beta(0) = pi/2 + 0.1, alpha_dot(0) = 0.5 rad/s and, unless given,
the steady-turn wheel rate (beta_ddot(0) = 0, eq. 15). No goal; success: not fallen and
``|beta(T) - pi/2| < lean_tolerance`` at the end.
"""

from __future__ import annotations

import numpy as np

from .base import BALANCE_CRITERION, LEAN_TOLERANCE, TaskSpec, balance_success

__all__ = ["TASK"]

TASK = TaskSpec(
    name="balance",
    keys={"lean_tolerance": LEAN_TOLERANCE},
    start={"x0": 0.0, "y0": 0.0, "alpha0": 0.0, "beta0": np.pi / 2 + 0.1, "gamma0": 0.0,
           "alpha_dot0": 0.5, "beta_dot0": 0.0, "gamma_dot0": None},
    duration=15.0,
    describe="stand up: beta -> pi/2 with beta_dot, alpha_dot, gamma_dot -> 0 (Sec. 4)",
    success=balance_success,
    criterion=BALANCE_CRITERION,
)
