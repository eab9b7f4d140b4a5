"""Stand (the full robot only, ``--robot full``): stay upright at rest, the wheel not
rolling, balanced by the flywheel's tilt (Sec. 2: the flywheel "produces lateral stability
when the wheel is stopped"). No goal; success as for balance: not fallen and
``|beta(T) - pi/2| < lean_tolerance`` at the end.
"""

from __future__ import annotations

import numpy as np

from .base import BALANCE_CRITERION, LEAN_TOLERANCE, TaskSpec, balance_success

__all__ = ["TASK"]

TASK = TaskSpec(
    name="stand",
    keys={"lean_tolerance": LEAN_TOLERANCE},
    start={"x0": 0.0, "y0": 0.0, "alpha0": 0.0, "beta0": np.pi / 2 + 0.05, "gamma0": 0.0,
           "alpha_dot0": 0.0, "beta_dot0": 0.0, "gamma_dot0": 0.0},
    duration=20.0,
    describe="stay upright at rest (wheel not rolling): the full robot's flywheel balance",
    success=balance_success,
    criterion=BALANCE_CRITERION,
)
