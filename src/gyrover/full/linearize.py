"""Linearisation of the full robot about its steady motions, as a ``control.StateSpace``.

A *steady motion* here: the accelerations of all six coordinates vanish and the rates
of the non-cyclic coordinates (beta, theta, beta_a) are zero, under the given constant
torques. alpha, gamma and gamma_a are cyclic (they enter neither M nor F), so
deviations from their nominal ramps obey time-invariant linear equations; the contact
point (x, y) is left out. Examples: standing still upright with the flywheel spinning
(any tilt), rolling straight upright at any speed.

With ``a = M^-1 F`` the Jacobians are ``da/dz = M^-1 (dF/dz - (dM/dz) a)``, from the
symbolic derivation (:mod:`gyrover.full.derivation`), differentiated once and evaluated
numerically; tests check them against finite differences of the generated kernels.
The evaluation and the solves are fixed sequences of IEEE operations
(:func:`gyrover.numerics.lambdify.lambdify_fixed`, :func:`gyrover.numerics.linalg.solve`):
the matrices, and the gains designed on them, have the same bits on every CPU.

``locked`` coordinates (e.g. ``("beta_a",)`` for a rigid tilt joint) are removed with
their rates and their equations (a lock is a constraint whose reaction acts on that
coordinate's equation only).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from functools import lru_cache

import numpy as np

from ..errors import SteadyMotionError
from ..numerics.lambdify import lambdify_fixed
from ..numerics.linalg import matmul, solve
from .names import Q_NAMES, TAU_NAMES, U_NAMES
from .params import FullParams

__all__ = ["linearize_full", "SteadyMotionError", "operating_point", "jacobians"]

#: Tolerance on the accelerations at the operating point [rad/s^2] (relative to g/R).
STEADY_TOL = 1e-9
_NONCYCLIC = ("beta", "theta", "beta_a")


@lru_cache(maxsize=1)
def _functions() -> dict:
    from .derivation import derive

    d = derive()
    args = (*d.params, *d.q, *d.u, *d.tau)
    M, F = d.mass_matrix, d.forcing
    zq = [d.q[i] for i in (1, 3, 4)]  # only beta, theta, beta_a appear
    return {
        "M": lambdify_fixed(args, M),
        "F": lambdify_fixed(args, F),
        "dMq": {str(z): lambdify_fixed(args, M.diff(z)) for z in zq},
        "dFq": {str(z): lambdify_fixed(args, F.diff(z)) for z in zq},
        "dFu": lambdify_fixed(args, F.jacobian(d.u)),
        "dFt": lambdify_fixed(args, F.jacobian(d.tau)),
    }


def operating_point(params: FullParams, point: Mapping[str, float] | None = None) -> dict:
    """Coordinates and rates of the operating point: upright at rest with the flywheel
    at ``params.flywheel_rate`` and tilt ``params.beta_a0``, updated by ``point``."""
    x = {n: 0.0 for n in (*Q_NAMES, *U_NAMES)}
    x.update(beta=math.pi / 2, beta_a=params.beta_a0, gamma_a_dot=params.flywheel_rate)
    for k, v in (point or {}).items():
        if k not in x:
            raise SteadyMotionError(f"unknown state {k!r} (choose from {', '.join(x)})")
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
            raise SteadyMotionError(f"{k} must be a number, got {v!r}")
        if not math.isfinite(float(v)):
            raise SteadyMotionError(f"{k} must be finite, got {v!r}")
        x[k] = float(v)
    if not 0.0 < x["beta"] < math.pi:
        raise SteadyMotionError(f"beta = {x['beta']} must be in (0, pi)")
    return x


def jacobians(params: FullParams, x: Mapping[str, float], tau=(0.0, 0.0, 0.0),
              keep: Iterable[int] | None = None) -> tuple:
    """(a, da/dq, da/du, da/dtau) at ``x`` for the coordinates ``keep`` (default all):
    accelerations (k,), and (k,6), (k,6), (k,3). The locked coordinates' equations are
    dropped before M is solved (their rates must be 0 in ``x``)."""
    f = _functions()
    keep = list(range(6)) if keep is None else list(keep)
    ix = np.ix_(keep, keep)
    q = [x[n] for n in Q_NAMES]
    u = [x[n] for n in U_NAMES]
    args = (*params.vector(), *q, *u, *[float(t) for t in tau])
    M = np.array(f["M"](*args), float)
    Mk = M[ix]
    a = solve(Mk, np.array(f["F"](*args), float).ravel()[keep])
    dq = np.zeros((len(keep), 6))
    for name in ("beta", "theta", "beta_a"):
        j = Q_NAMES.index(name)
        rhs = np.array(f["dFq"][name](*args), float).ravel()[keep]
        rhs -= matmul(np.array(f["dMq"][name](*args), float)[ix], a[:, None])[:, 0]
        dq[:, j] = solve(Mk, rhs)
    du = solve(Mk, np.array(f["dFu"](*args), float)[keep])
    dt = solve(Mk, np.array(f["dFt"](*args), float)[keep])
    return a, dq, du, dt


def linearize_full(
    params: FullParams | None = None,
    point: Mapping[str, float] | None = None,
    *,
    tau: Iterable[float] = (0.0, 0.0, 0.0),
    locked: Iterable[str] | None = None,
    inputs: Iterable[str] = TAU_NAMES,
):
    """Linearise the full robot about a steady motion.

    Parameters
    ----------
    params : FullParams
        The robot (default ``FullParams()``).
    point : mapping, optional
        Coordinates and rates (names of :data:`Q_NAMES` and :data:`U_NAMES`) that differ
        from :func:`operating_point`'s default (upright at rest, flywheel spinning).
    tau : 3 floats
        Constant torques (tau_d, tau_t, tau_s) at the operating point [N m].
    locked : names, optional
        Coordinates held rigid; default ``("beta_a",)`` when ``params.tilt_locked``.
    inputs : names
        Which torques are inputs (subset of ``tau_d, tau_t, tau_s``).

    Returns
    -------
    control.StateSpace
        States: the unlocked coordinates (deviations from their nominal values or
        ramps) then their rates; inputs the chosen torques; outputs the states.

    Raises
    ------
    SteadyMotionError
        If the point is not a steady motion (a non-cyclic coordinate moves or an
        acceleration is not zero), or a name or value is invalid.
    """
    import control

    params = params if params is not None else FullParams()
    if locked is None:
        locked = ("beta_a",) if params.tilt_locked else ()
    locked = tuple(locked)
    for n in locked:
        if n not in Q_NAMES:
            raise SteadyMotionError(f"cannot lock {n!r} (choose from {', '.join(Q_NAMES)})")
    inputs = tuple(inputs)
    for n in inputs:
        if n not in TAU_NAMES:
            raise SteadyMotionError(f"unknown input {n!r} (choose from {', '.join(TAU_NAMES)})")
    tau = tuple(float(t) for t in tau)
    if len(tau) != 3 or not all(math.isfinite(t) for t in tau):
        raise SteadyMotionError("tau must be three finite torques (tau_d, tau_t, tau_s)")
    x = operating_point(params, point)
    for n in locked:
        x[n + "_dot"] = 0.0
    keep = [i for i, n in enumerate(Q_NAMES) if n not in locked]
    for n in _NONCYCLIC:
        if n not in locked and abs(x[n + "_dot"]) > 0.0:
            raise SteadyMotionError(f"not a steady motion: {n}_dot = {x[n + '_dot']} (must be 0)")
    a, dq, du, dt = jacobians(params, x, tau, keep)
    scale = params.g / params.R
    bad = [(Q_NAMES[i], a[r]) for r, i in enumerate(keep) if abs(a[r]) > STEADY_TOL * scale]
    if bad:
        raise SteadyMotionError("not a steady motion: " + ", ".join(
            f"{n}_ddot = {v:.3g}" for n, v in bad))
    k = len(keep)
    A = np.zeros((2 * k, 2 * k))
    A[:k, k:] = np.eye(k)
    A[k:, :k] = dq[:, keep]
    A[k:, k:] = du[:, keep]
    cols = [TAU_NAMES.index(n) for n in inputs]
    B = np.zeros((2 * k, len(cols)))
    B[k:, :] = dt[:, cols]
    names = [Q_NAMES[i] for i in keep] + [U_NAMES[i] for i in keep]
    return control.ss(A, B, np.eye(2 * k), np.zeros((2 * k, len(cols))),
                      states=names, inputs=list(inputs), outputs=names, name="gyrover-full")
