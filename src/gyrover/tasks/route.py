"""Routes, paper Sec. 6 and Fig. 5: follow a polyline of waypoints segment by segment to
its last point.

Reference: the route vector of :func:`gyrover.control.route.route_ref` (its layout is
shared with the route laws, which read it). Error: the distance from A to the last
waypoint. Default start: (0, -0.3) m, heading 0, upright, at rest; default waypoints
``"0,0 4,0 4,4 0,4"``. Success: not fallen and within ``goal_tolerance`` of the last
waypoint during the run.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ..control.route import (
    DEFAULT_WAYPOINTS,
    RF_X_LAST,
    RF_Y_LAST,
    distance_to_polyline,
    parse_waypoints,
    route_ref,
    waypoints_of,
)
from ..elementary import hypot_k
from ..model import SX, SY
from .base import GOAL_TOLERANCE, HALF_PI, TaskSpec

__all__ = ["route_distance_k", "TASK"]


@kernel
def route_distance_k(s, ref):
    """Distance [m] from the contact point A to the last waypoint."""
    return hypot_k(s[SX] - ref[RF_X_LAST], s[SY] - ref[RF_Y_LAST])


def _route_make_ref(cfg: dict) -> np.ndarray:
    w = cfg.get("waypoints", DEFAULT_WAYPOINTS)
    pts = parse_waypoints(w) if isinstance(w, str) else np.asarray(w, dtype=float)
    return route_ref(pts)


def _route_summary(final_state: np.ndarray, ref: np.ndarray) -> dict:
    s = np.asarray(final_state, dtype=float)
    return {
        "final_distance_to_goal": float(route_distance_k(s, ref)),
        "final_distance_to_route": distance_to_polyline(s[:2], waypoints_of(ref)),
    }


TASK = TaskSpec(
    name="route",
    keys={"waypoints": DEFAULT_WAYPOINTS, "goal_tolerance": GOAL_TOLERANCE},
    make_ref=_route_make_ref,
    distance=route_distance_k,
    start={"x0": 0.0, "y0": -0.3, "alpha0": 0.0, "beta0": HALF_PI, "gamma0": 0.0,
           "alpha_dot0": 0.0, "beta_dot0": 0.0, "gamma_dot0": 0.0},
    duration=40.0,
    summary=_route_summary,
    describe="follow a polyline of waypoints segment by segment to its last point "
             "(Sec. 6, Fig. 5); waypoints as 'x1,y1 x2,y2 ...'",
)
