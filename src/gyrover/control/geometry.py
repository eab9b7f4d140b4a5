"""Error quantities of the tracking tasks (paper Secs. 5 and 6), derived from eq. (17).

Everything here follows from the contact-point kinematics of eq. (17) (with eq. (16)
corrected, see ``shared/paper/conventions.md``)::

    x_a' = R u_gamma cos(alpha),    y_a' = R u_gamma sin(alpha)

i.e. the contact point A moves like a unicycle with speed ``v = R u_gamma`` [m/s] along
the heading ``alpha`` and turns at ``alpha' = u_alpha`` [rad/s] (velocity-command
model, eq. 18). Units: lengths in m, angles in rad, ``u_alpha`` and ``u_gamma`` in rad/s.

Position control (Sec. 5, Fig. 4), goal G = (g_x, g_y)
------------------------------------------------------
``e = |A - G|`` (distance to the goal), ``theta = atan2(y_a - g_y, x_a - g_x)`` (polar
angle of A seen from G), ``psi = theta - alpha`` (wrapped to [-pi, pi)). Then::

    e'   = R u_gamma cos(psi)                                (eq. 19, first row)
    psi' = -u_alpha - R u_gamma sin(psi) / e                 (eq. 19 corrected)

The paper prints ``psi' = -u_alpha - sin(psi) u_gamma / e``: the factor R is missing
(the term must be an angular rate: ``R u_gamma`` is a speed, divided by a length).
Note that with this ``theta`` (pointing from G to A) the robot approaches the goal when
``cos(psi) < 0``; the bearing from A to the goal is ``theta + pi``.

Line tracking (Sec. 6, Fig. 6), line from P1 = (x_1, y_1) to P2 = (x_2, y_2)
------------------------------------------------------------------------------
The paper puts P1 at the origin; here it is general (the route chains segments).
With ``L = |P2 - P1|``::

    r     = |A - P1|                      theta = atan2(y_a - y_1, x_a - x_1)
    phi   = atan2(y_2 - y_1, x_2 - x_1)   (constant: direction of the line)
    n     = r sin(phi - theta)            (signed distance to the line, > 0 to its right)
    e     = |n| = r |sin(phi - theta)|    (distance to the line)
    d     = |A - P2|                      (distance to the second point)
    chi   = atan2(y_2 - y_a, x_2 - x_a)   (bearing from A to P2; the paper's psi in Sec. 6)
    p     = r cos(theta - alpha) - L cos(phi - alpha) = -d cos(chi - alpha)

and their rates::

    r'     = R u_gamma cos(theta - alpha)
    theta' = R u_gamma sin(alpha - theta) / r
    n'     = R u_gamma sin(phi - alpha)
    e e'   = r R u_gamma sin(phi - alpha) sin(phi - theta)     (as printed)
    d d'   = p R u_gamma                                       (printed with "u_r")
    p'     = R u_gamma - u_alpha d sin(chi - alpha)
    chi'   = R u_gamma sin(chi - alpha) / d

Two layers, as in :mod:`gyrover.model`: ``*_k`` kernels (component-first,
array-agnostic, usable from numba) and public helpers on arrays of states with a
*leading* batch dimension, ``s`` of shape ``(..., 8)``.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel, where
from ..elementary import atan2_k, cos_k, hypot_k, sin_k, sincos_k
from ..model import N_STATE, SA, SX, SY, UA, UG

__all__ = [
    "wrap_k",
    "polar_error_k",
    "polar_rates_k",
    "polar_rates_printed_k",
    "line_error_k",
    "line_rates_k",
    "segment_frame_k",
    "polar_errors",
    "polar_rates",
    "line_errors",
    "line_rates",
    "POLAR_NAMES",
    "LINE_NAMES",
]

#: Names of the position-control quantities returned by :func:`polar_errors`.
POLAR_NAMES: tuple[str, ...] = ("e", "theta", "psi")
#: Names of the line-tracking quantities returned by :func:`line_errors`.
LINE_NAMES: tuple[str, ...] = ("r", "theta", "phi", "n", "e", "d", "chi", "p")


# --------------------------------------------------------------------------- kernels
@kernel
def wrap_k(a):
    """Angle ``a`` wrapped to [-pi, pi)."""
    return a - 2.0 * np.pi * np.floor((a + np.pi) / (2.0 * np.pi))


@kernel
def polar_error_k(x, y, alpha, gx, gy):
    """(e, theta, psi) of Sec. 5 for the goal (gx, gy); psi = 0 where e = 0 (as the paper)."""
    dx = x - gx
    dy = y - gy
    e = hypot_k(dx, dy)
    theta = atan2_k(dy, dx)
    psi = where(e > 0.0, wrap_k(theta - alpha), 0.0 * e)
    return e, theta, psi


@kernel
def polar_rates_k(R, e, psi, ua, ug):
    """(e', psi') of eq. (19), corrected (R in the psi' term), for e > 0."""
    return R * ug * cos_k(psi), -ua - R * ug * sin_k(psi) / e


@kernel
def polar_rates_printed_k(e, psi, ua, ug):
    """(e', psi') with psi' as printed in eq. (19) (no R); for comparison only."""
    return cos_k(psi) * ug, -ua - sin_k(psi) * ug / e


@kernel
def line_error_k(x, y, alpha, x1, y1, x2, y2):
    """(r, theta, phi, n, e, d, chi, p) of Sec. 6 for the line P1 -> P2 (see module doc)."""
    ax = x - x1
    ay = y - y1
    r = hypot_k(ax, ay)
    theta = atan2_k(ay, ax)
    phi = atan2_k(y2 - y1, x2 - x1)
    L = hypot_k(x2 - x1, y2 - y1)
    # n = r sin(phi - theta), written without theta so that it is exact at r = 0
    sp, cp = sincos_k(phi)
    n = ax * sp - ay * cp
    bx = x2 - x
    by = y2 - y
    d = hypot_k(bx, by)
    chi = atan2_k(by, bx)
    p = r * cos_k(theta - alpha) - L * cos_k(phi - alpha)
    return r, theta, phi, n, np.abs(n), d, chi, p


@kernel
def line_rates_k(R, r, theta, phi, n, d, chi, p, alpha, ua, ug):
    """(r', theta', n', e', d', p', chi') of Sec. 6 (see module doc); e' uses sign(n)."""
    v = R * ug
    r_dot = v * cos_k(theta - alpha)
    theta_dot = v * sin_k(alpha - theta) / r
    n_dot = v * sin_k(phi - alpha)
    e_dot = np.sign(n) * n_dot
    d_dot = p * v / d
    s_chi = sin_k(chi - alpha)
    p_dot = v - ua * d * s_chi
    chi_dot = v * s_chi / d
    return r_dot, theta_dot, n_dot, e_dot, d_dot, p_dot, chi_dot


@kernel
def segment_frame_k(x, y, x1, y1, x2, y2):
    """Path coordinates of A relative to the directed segment P1 -> P2.

    Returns ``(s, lat, phi, L)``: ``s`` the along-track coordinate of A measured from
    P2 (negative before the end point, positive past it), ``lat`` the signed cross-track
    offset (positive to the *left* of the direction of travel, ``lat = -n``), ``phi``
    the direction of the segment and ``L`` its length [m].
    """
    tx = x2 - x1
    ty = y2 - y1
    L = hypot_k(tx, ty)
    phi = atan2_k(ty, tx)
    sn, c = sincos_k(phi)
    s = (x - x2) * c + (y - y2) * sn
    lat = -(x - x2) * sn + (y - y2) * c
    return s, lat, phi, L


# ------------------------------------------------------------------ public array API
def _comp(s: np.ndarray) -> np.ndarray:
    s = np.asarray(s, dtype=float)
    if s.shape[-1:] != (N_STATE,):
        raise ValueError(f"states must have shape (..., 8), got {s.shape}")
    return np.moveaxis(s, -1, 0)


def polar_errors(s: np.ndarray, goal: tuple[float, float] = (0.0, 0.0)) -> dict[str, np.ndarray]:
    """Sec. 5 quantities ``e, theta, psi`` for states ``s`` of shape (..., 8)."""
    c = _comp(s)
    e, theta, psi = polar_error_k(c[SX], c[SY], c[SA], float(goal[0]), float(goal[1]))
    return dict(zip(POLAR_NAMES, (e, theta, psi), strict=True))


def polar_rates(
    s: np.ndarray, u: np.ndarray, R: float, goal: tuple[float, float] = (0.0, 0.0)
) -> dict[str, np.ndarray]:
    """Rates ``e_dot, psi_dot`` of eq. (19) (corrected) for states (..., 8), inputs (..., 2)."""
    c = _comp(s)
    uc = np.moveaxis(np.asarray(u, dtype=float), -1, 0)
    e, _, psi = polar_error_k(c[SX], c[SY], c[SA], float(goal[0]), float(goal[1]))
    ed, pd = polar_rates_k(R, e, psi, uc[UA], uc[UG])
    return {"e_dot": ed, "psi_dot": pd}


def line_errors(
    s: np.ndarray, p2: tuple[float, float], p1: tuple[float, float] = (0.0, 0.0)
) -> dict[str, np.ndarray]:
    """Sec. 6 quantities (:data:`LINE_NAMES`) for states of shape (..., 8)."""
    c = _comp(s)
    out = line_error_k(c[SX], c[SY], c[SA], float(p1[0]), float(p1[1]), float(p2[0]),
                       float(p2[1]))
    return dict(zip(LINE_NAMES, out, strict=True))


def line_rates(
    s: np.ndarray, u: np.ndarray, R: float, p2: tuple[float, float],
    p1: tuple[float, float] = (0.0, 0.0),
) -> dict[str, np.ndarray]:
    """Rates ``r_dot, theta_dot, n_dot, e_dot, d_dot, p_dot, chi_dot`` of Sec. 6."""
    c = _comp(s)
    uc = np.moveaxis(np.asarray(u, dtype=float), -1, 0)
    r, th, phi, n, _, d, chi, p = line_error_k(c[SX], c[SY], c[SA], float(p1[0]), float(p1[1]),
                                               float(p2[0]), float(p2[1]))
    out = line_rates_k(R, r, th, phi, n, d, chi, p, c[SA], uc[UA], uc[UG])
    names = ("r_dot", "theta_dot", "n_dot", "e_dot", "d_dot", "p_dot", "chi_dot")
    return dict(zip(names, out, strict=True))
