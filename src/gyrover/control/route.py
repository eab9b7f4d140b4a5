"""Routes: line tracking along a polyline of waypoints (paper Sec. 6, Fig. 5).

A route is a chain of straight segments ``W_0 -> W_1 -> ... -> W_{n-1}``; the robot
tracks one segment at a time with a line-tracking law and switches to the next segment
when the end point of the current one is reached, as in the corridor example of Fig. 5.
The goal is the last waypoint.

Reference layout (``ref``, length :data:`REF_LEN`)::

    ref = [n, x_last, y_last, x_0, y_0, x_1, y_1, ..., x_{M-1}, y_{M-1},
           rest_0, ..., rest_{M-2}]

with ``n`` waypoints (``2 <= n <= M =`` :data:`MAX_WAYPOINTS`), the last one repeated
in slots 1-2 (so the goal distance is cheap) and the unused slots padded with the last
waypoint; ``rest_j`` is the path length after the end point of segment j (0 from the
last segment on), computed once here rather than at every sample by the law (a loop
of square roots in the law kept its lane loop from vectorising). Build it with
:func:`route_ref`.

Controllers registered here (task ``"route"``):

``improved``
    The improved line law of :mod:`gyrover.control.line` on the current segment; the
    segment ends when the contact point passes the normal to the segment through its end
    point, less ``switch_distance`` (0 by default: exactly at the end point). The speed
    schedule uses the path length still to go, and the turn onto each segment is planned
    as in the line law (issue 15). On the last segment it shuttles through the last
    waypoint like the line law. Memory: ``[segment, latch, direction]``.
``paper``
    Proposition 3 (eqs. 25-27, as published) on the current segment, with P1 = W_i and
    P2 = W_{i+1}; it switches when A comes within ``switch_radius`` of W_{i+1}.
"""

from __future__ import annotations

import re

import numpy as np
from pydantic import Field

from .._jit import kernel, where
from ..elementary import hypot_k
from ..layout import field_index
from ..model import SX, SY, UA, UG
from .base import Controller
from .line import ImprovedLineGains, PaperLineGains, paper_line_inputs_k, plan_gains_k
from .position import G_LATCH_BAND, G_OVERSHOOT, improved_inputs_k, update_latch_k

__all__ = [
    "MAX_WAYPOINTS",
    "REF_LEN",
    "RouteGains",
    "PaperRouteGains",
    "route_ref",
    "parse_waypoints",
    "waypoints_of",
    "distance_to_polyline",
    "IMPROVED",
    "PAPER",
]

#: Largest number of waypoints a route may have.
MAX_WAYPOINTS = 16
#: Route reference: the number of waypoints, the last waypoint (x, y), then the waypoints
#: (x at RF_W0 + 2 i, y at RF_W0 + 2 i + 1), then the path length after the end of each
#: segment j (at RF_REST0 + j).
RF_N, RF_X_LAST, RF_Y_LAST, RF_W0 = 0, 1, 2, 3
RF_REST0 = RF_W0 + 2 * MAX_WAYPOINTS
#: Length of the route reference vector.
REF_LEN = RF_REST0 + MAX_WAYPOINTS - 1
#: The default route: three 4 m segments with two right-angle turns.
DEFAULT_WAYPOINTS = "0,0 4,0 4,4 0,4"


class RouteGains(ImprovedLineGains):
    """Gains of the improved route law: those of the improved line law, plus switching."""

    switch_distance: float = Field(
        0.0, ge=0, allow_inf_nan=False,
        description="switch segment this far before the end point's normal [m]",
    )


#: Gain indices of the improved route law: the improved line law's (``G_*``, ``GL_*``) and
#: the switching distance.
GR = field_index(RouteGains, base=ImprovedLineGains)
GR_SWITCH_DISTANCE = GR["switch_distance"]


class PaperRouteGains(PaperLineGains):
    """Gains of Prop. 3 per segment, plus the switching radius."""

    switch_radius: float = Field(0.05, gt=0, allow_inf_nan=False,
                                 description="switch segment within this distance of its end [m]")


#: Gain indices of the published route law: Prop. 3's (``GP_*`` of gyrover.control.line)
#: and the switching radius.
GRP = field_index(PaperRouteGains, base=PaperLineGains)
GRP_SWITCH_RADIUS = GRP["switch_radius"]
#: Memory of the route laws: the current segment, the turn latch and the direction of
#: travel (improved; the published law keeps the segment only).
C_SEG, C_LATCH, C_DIR = 0, 1, 2


# ------------------------------------------------------------------------ reference
def parse_waypoints(text: str) -> np.ndarray:
    """``"x0,y0 x1,y1 ..."`` (pairs separated by spaces or ';') -> array (n, 2).

    Raises ``ValueError`` for an item that is not a pair of numbers.
    """
    norm = re.sub(r"\s*,\s*", ",", str(text).strip())
    pts = []
    for item in re.split(r"[;\s]+", norm):
        if not item:
            continue
        parts = item.split(",")
        if len(parts) != 2:
            raise ValueError(f"waypoints: expected 'x,y' pairs separated by spaces, got {item!r}")
        try:
            pts.append((float(parts[0]), float(parts[1])))
        except ValueError:
            raise ValueError(f"waypoints: not a number in {item!r}") from None
    return np.array(pts, dtype=float).reshape(-1, 2)


def route_ref(waypoints: np.ndarray) -> np.ndarray:
    """The reference vector (layout in the module doc) for waypoints of shape (n, 2).

    Raises ``ValueError`` unless ``2 <= n <= MAX_WAYPOINTS``, all coordinates are finite
    and consecutive waypoints are distinct.
    """
    w = np.asarray(waypoints, dtype=float)
    if w.ndim != 2 or w.shape[1] != 2:
        raise ValueError(f"waypoints must have shape (n, 2), got {w.shape}")
    n = w.shape[0]
    if not 2 <= n <= MAX_WAYPOINTS:
        raise ValueError(f"waypoints: a route needs 2 to {MAX_WAYPOINTS} points, got {n}")
    if not np.all(np.isfinite(w)):
        raise ValueError("waypoints must be finite")
    seg = np.hypot(*np.diff(w, axis=0).T)
    if np.any(seg == 0.0):
        i = int(np.flatnonzero(seg == 0.0)[0])
        raise ValueError(f"waypoints {i} and {i + 1} coincide")
    pad = np.vstack([w, np.repeat(w[-1:], MAX_WAYPOINTS - n, axis=0)])
    head = np.concatenate([[float(n)], w[-1], pad.ravel()])
    return np.concatenate([head, _rest_after_k(head, np.arange(MAX_WAYPOINTS - 1.0))])


@kernel
def _rest_after_k(ref, seg):
    """Path length after the end point of segment ``seg``: the segments' lengths
    (:func:`~gyrover.elementary.hypot_k`) summed from ``seg + 1`` on, in that order."""
    n = ref[RF_N]
    rest = 0.0 * seg
    for j in range(MAX_WAYPOINTS - 1):
        ax = ref[RF_W0 + 2 * j]
        ay = ref[RF_W0 + 1 + 2 * j]
        bx = ref[RF_W0 + 2 + 2 * j]
        by = ref[RF_W0 + 3 + 2 * j]
        after = 1.0 * ((j > seg) & (j < n - 1.0))
        rest = rest + after * hypot_k(bx - ax, by - ay)
    return rest


def waypoints_of(ref: np.ndarray) -> np.ndarray:
    """The waypoints (n, 2) stored in a route reference vector."""
    ref = np.asarray(ref, dtype=float)
    n = int(ref[RF_N])
    return ref[RF_W0:RF_W0 + 2 * n].reshape(n, 2)


def distance_to_polyline(xy: np.ndarray, waypoints: np.ndarray) -> float:
    """Distance [m] from the point ``xy`` to the polyline through ``waypoints``."""
    p = np.asarray(xy, dtype=float)
    w = np.asarray(waypoints, dtype=float)
    a, b = w[:-1], w[1:]
    ab = b - a
    tt = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    q = a + tt[:, None] * ab
    return float(np.min(np.hypot(*(p - q).T)))


# ------------------------------------------------------------------ segment selection
@kernel
def _segment_k(ref, seg):
    """(x1, y1, x2, y2, rest, last): segment ``seg`` of the route, the path length after
    its end point and whether it is the last segment (all component-first)."""
    # selection by arithmetic (exactly one j matches): np.where would change the type of
    # the loop variables under numba (it returns 0-d arrays for scalars)
    n = ref[RF_N]
    x1 = 0.0 * seg
    y1 = 0.0 * seg
    x2 = 0.0 * seg
    y2 = 0.0 * seg
    rest = 0.0 * seg
    for j in range(MAX_WAYPOINTS - 1):
        here = 1.0 * (seg == j)
        x1 = x1 + here * ref[RF_W0 + 2 * j]
        y1 = y1 + here * ref[RF_W0 + 1 + 2 * j]
        x2 = x2 + here * ref[RF_W0 + 2 + 2 * j]
        y2 = y2 + here * ref[RF_W0 + 3 + 2 * j]
        rest = rest + here * ref[RF_REST0 + j]  # exactly rest_seg: the other terms are +0
    return x1, y1, x2, y2, rest, seg >= n - 2.0


# -------------------------------------------------------------------- improved route
@kernel
def _improved_init(s, pc, g, ref, cs):
    cs[C_SEG] = 0.0 * s[SX]
    cs[C_DIR] = 1.0 + 0.0 * s[SX]
    x1, y1, x2, y2, rest, last = _segment_k(ref, cs[C_SEG])
    ua, ug, err, s_t = improved_inputs_k(s, pc, g, x1, y1, x2, y2, cs[C_DIR],
                                         1.0 + 0.0 * s[SX], rest, plan_gains_k(g))
    cs[C_LATCH] = where(err >= 0.0, 1.0, -1.0)


@kernel
def _improved_law(t, s, pc, g, ref, cs, u):
    x1, y1, x2, y2, rest, last = _segment_k(ref, cs[C_SEG])
    sd = where(last, cs[C_DIR], 1.0)
    ua, ug, err, s_t = improved_inputs_k(s, pc, g, x1, y1, x2, y2, sd, cs[C_LATCH], rest,
                                         plan_gains_k(g))
    u[UA] = ua
    u[UG] = ug
    cs[C_LATCH] = update_latch_k(err, cs[C_LATCH], g[G_LATCH_BAND])
    # end point reached (its normal passed, less switch_distance): next segment
    cs[C_SEG] = where(np.logical_not(last) & (s_t >= -g[GR_SWITCH_DISTANCE]), cs[C_SEG] + 1.0,
                      cs[C_SEG])
    # last segment: shuttle through the last waypoint as the line law does
    cs[C_DIR] = where(last & (s_t > g[G_OVERSHOOT]), -cs[C_DIR], cs[C_DIR])


IMPROVED = Controller(
    task="route", name="improved", plant="velocity", gains=RouteGains,
    law=_improved_law, init=_improved_init, n_memory=3,
    describe="improved line law per segment, switching at each end point (Fig. 5)",
    extra={"stateful": True},
    lanes=True,
)


# ----------------------------------------------------------------------- paper route
@kernel
def _paper_init(s, pc, g, ref, cs):
    cs[C_SEG] = 0.0 * s[SX]


@kernel
def _paper_law(t, s, pc, g, ref, cs, u):
    x1, y1, x2, y2, rest, last = _segment_k(ref, cs[C_SEG])
    ua, ug = paper_line_inputs_k(s, pc, g, x1, y1, x2, y2)
    u[UA] = ua
    u[UG] = ug
    near = hypot_k(s[SX] - x2, s[SY] - y2) < g[GRP_SWITCH_RADIUS]
    cs[C_SEG] = where(np.logical_not(last) & near, cs[C_SEG] + 1.0, cs[C_SEG])


PAPER = Controller(
    task="route", name="paper", plant="velocity", gains=PaperRouteGains,
    law=_paper_law, init=_paper_init, n_memory=1,
    describe="Prop. 3 as published on each segment, switching within switch_radius",
    extra={"stateful": True},
    lanes=True,
)
