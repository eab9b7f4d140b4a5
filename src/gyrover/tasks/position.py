"""Position (point-to-point) control, paper Sec. 5 and Sec. 7.2: drive the contact point A
to the goal ``(goal_x, goal_y)`` without falling.

Reference ``ref = [goal_x, goal_y]``. Error: the distance ``e`` from A to the goal
(eq. 19). Default start: A at (3, 4) m, heading 0, upright, at rest (Sec. 7.2).
Success: not fallen and within ``goal_tolerance`` of the goal during the run.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ..control.position import N_REF, RF_GOAL_X, RF_GOAL_Y
from ..elementary import hypot_k
from ..model import SX, SY
from .base import GOAL_TOLERANCE, HALF_PI, TaskSpec

__all__ = ["position_distance_k", "TASK"]


@kernel
def position_distance_k(s, ref):
    """Distance [m] from the contact point A to the goal ``(ref[RF_GOAL_X], ref[RF_GOAL_Y])``."""
    return hypot_k(s[SX] - ref[RF_GOAL_X], s[SY] - ref[RF_GOAL_Y])


def _position_ref(cfg: dict) -> np.ndarray:
    ref = np.zeros(N_REF)
    ref[RF_GOAL_X], ref[RF_GOAL_Y] = float(cfg["goal_x"]), float(cfg["goal_y"])
    return ref


def _position_summary(final_state: np.ndarray, ref: np.ndarray) -> dict:
    return {"final_distance_to_goal": float(position_distance_k(np.asarray(final_state), ref))}


TASK = TaskSpec(
    name="position",
    keys={"goal_x": 0.0, "goal_y": 0.0, "goal_tolerance": GOAL_TOLERANCE},
    make_ref=_position_ref,
    distance=position_distance_k,
    start={"x0": 3.0, "y0": 4.0, "alpha0": 0.0, "beta0": HALF_PI, "gamma0": 0.0,
           "alpha_dot0": 0.0, "beta_dot0": 0.0, "gamma_dot0": 0.0},
    duration=40.0,
    summary=_position_summary,
    describe="drive the contact point to (goal_x, goal_y) without falling (Sec. 5, 7.2)",
)
