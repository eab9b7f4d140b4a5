"""Linearisation of the Gyrover about its steady motions, as a ``control.StateSpace``.

The specification and the numbers are in :mod:`gyrover.control.linear` (steady motions,
state sets, Jacobians from the Kane derivation); this module names them for
python-control and dispatches ``robot="full"``.
"""

from __future__ import annotations

import numpy as np

from ..control.linear import (
    ANGLE_STATES,
    REDUCED_STATES,
    SteadyMotionError,
    jacobians,
    linear_model,
    steady_beta,
)
from ..params import Params

__all__ = ["linearize", "steady_beta", "jacobians", "SteadyMotionError", "REDUCED_STATES",
           "ANGLE_STATES"]


def _full_linearize(beta, alpha_dot, gamma_dot, params, plant, states, **kwargs):
    """``robot="full"``: :func:`gyrover.full.linearize.linearize_full` about the point given
    by beta, alpha_dot, gamma_dot (None: that coordinate's default, upright at rest)."""
    from ..full.linearize import linearize_full

    if plant != "torque" or states != "reduced":
        raise ValueError("robot='full' takes the torque inputs and its own state set "
                         "(plant='torque', states='reduced')")
    point = {k: float(v) for k, v in (("beta", beta), ("alpha_dot", alpha_dot),
                                      ("gamma_dot", gamma_dot)) if v is not None}
    return linearize_full(params, point, **kwargs)


def linearize(
    robot: str = "disk",
    *,
    beta: float | None = None,
    alpha_dot: float | None = 0.0,
    gamma_dot: float | None = None,
    params: Params | None = None,
    plant: str = "torque",
    states: str = "reduced",
    **kwargs,
):
    """Linearise the robot about a steady motion: a named ``control.StateSpace``.

    Parameters
    ----------
    robot : {"disk", "full"}
        ``"disk"``: the rolling disk of eq. (1) (or eq. 18 with ``plant="velocity"``);
        ``"full"``: the flywheel robot, :func:`gyrover.full.linearize.linearize_full`
        about beta, alpha_dot, gamma_dot (``params`` a ``FullParams``; further keyword
        arguments ``tau``, ``locked``, ``inputs`` passed on).
    beta, alpha_dot, gamma_dot : float or None
        The operating point: lean beta [rad], steering rate alpha_dot [rad/s], wheel rate
        gamma_dot [rad/s]; ``beta_dot = 0``, zero torques. Leave ``gamma_dot`` None to
        take the steady turn's (eq. 15) at ``beta`` and ``alpha_dot``; leave ``beta``
        None to solve the relation for the beta nearest pi/2. Straight rolling:
        ``beta=pi/2, alpha_dot=0, gamma_dot=...``.
    params : Params, optional
        Physical parameters (default :class:`Params`).
    plant : {"torque", "velocity"}
        Inputs (u1, u2) of eq. (1) or rate commands (u_alpha, u_gamma) of eq. (18).
    states : {"reduced", "angles"}
        State set (module docstring).

    Returns
    -------
    control.StateSpace
        ``dx = A x + B u`` for deviations from the steady motion; states, inputs and
        outputs named; ``sys.operating_point`` is a dict of beta, alpha_dot, gamma_dot.

    Raises
    ------
    SteadyMotionError
        If the point is not a steady motion (|beta_ddot| > 1e-9 of its scale), or beta is
        outside (0, pi), or a value is not a finite number.
    """
    import control

    if robot == "full":
        return _full_linearize(beta=beta, alpha_dot=alpha_dot, gamma_dot=gamma_dot,
                               params=params, plant=plant, states=states, **kwargs)
    if robot != "disk":
        raise ValueError(f"unknown robot {robot!r} (disk or full)")
    if kwargs:
        raise TypeError(f"unexpected argument {sorted(kwargs)[0]!r} for robot='disk'")
    A, B, names, inputs, op = linear_model(params, beta=beta, alpha_dot=alpha_dot,
                                           gamma_dot=gamma_dot, plant=plant, states=states)
    n = len(names)
    sys = control.ss(A, B, np.eye(n), np.zeros((n, 2)), states=list(names),
                     inputs=list(inputs), outputs=list(names),
                     name=f"gyrover_disk_{plant}")
    sys.operating_point = op
    return sys
