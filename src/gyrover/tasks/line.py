"""Line tracking, paper Sec. 6 and Sec. 7.3: follow the line from the origin P1 to
``P2 = (line_x2, line_y2)`` and reach its end.

Reference ``ref = [0, 0, line_x2, line_y2]``. Errors (Fig. 6): ``d``, the distance from A
to P2 (monitored as the goal distance), and ``e``, the distance from A to the line.
Default start: (0, -0.3) m, heading 0, upright, at rest. Success: not fallen and within
``goal_tolerance`` of P2 during the run.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ..control.geometry import line_error_k
from ..control.line import N_REF, RF_X1, RF_X2, RF_Y1, RF_Y2
from ..elementary import hypot_k
from ..model import SA, SX, SY
from .base import GOAL_TOLERANCE, HALF_PI, TaskSpec

__all__ = ["line_distance_k", "line_offset_k", "TASK"]


@kernel
def line_distance_k(s, ref):
    """Distance [m] from the contact point A to the line's end point P2 (the paper's d)."""
    return hypot_k(s[SX] - ref[RF_X2], s[SY] - ref[RF_Y2])


@kernel
def line_offset_k(s, ref):
    """Distance [m] from A to the (infinite) line through P1 and P2 (the paper's e)."""
    r, theta, phi, n, e, d, chi, p = line_error_k(s[SX], s[SY], s[SA], ref[RF_X1], ref[RF_Y1],
                                                  ref[RF_X2], ref[RF_Y2])
    return e


def _line_ref(cfg: dict) -> np.ndarray:
    x2, y2 = float(cfg["line_x2"]), float(cfg["line_y2"])
    if x2 == 0.0 and y2 == 0.0:
        raise ValueError("line_x2, line_y2: the line needs a second point other than the origin")
    ref = np.zeros(N_REF)  # P1 at the origin
    ref[RF_X2], ref[RF_Y2] = x2, y2
    return ref


def _line_summary(final_state: np.ndarray, ref: np.ndarray) -> dict:
    s = np.asarray(final_state, dtype=float)
    return {
        "final_distance_to_goal": float(line_distance_k(s, ref)),
        "final_distance_to_line": float(line_offset_k(s, ref)),
    }


TASK = TaskSpec(
    name="line",
    keys={"line_x2": 5.0, "line_y2": 0.0, "goal_tolerance": GOAL_TOLERANCE},
    make_ref=_line_ref,
    distance=line_distance_k,
    start={"x0": 0.0, "y0": -0.3, "alpha0": 0.0, "beta0": HALF_PI, "gamma0": 0.0,
           "alpha_dot0": 0.0, "beta_dot0": 0.0, "gamma_dot0": 0.0},
    duration=40.0,
    summary=_line_summary,
    describe="follow the line from the origin to (line_x2, line_y2) and reach its end "
             "(Sec. 6, 7.3)",
)
