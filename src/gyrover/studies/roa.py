"""Regions of attraction: where a law succeeds over a grid of starts.

Every map builds one batch of runs (one row of inputs per run), runs it with
:func:`gyrover.distributed.run_batch` (chunks on all local cores, or on a Dask cluster
with ``dask=ADDRESS``; results identical either way) and judges each run by its task's
success criterion (:func:`gyrover.studies.batch.success`, the one ``gyrover run`` uses).

Balance (:func:`roa_balance`): a grid over ``(beta0 - pi/2, beta_dot0, alpha_dot0)``;
``gamma_dot0`` is the steady-turn value
(:func:`gyrover.control.balance.steady_turn_gamma_dot`), so ``beta_ddot(0) = 0`` and the
Prop. 1 domain D (``sigma < pi/2``) is a polygon in the ``(beta0 - pi/2, beta_dot0)``
plane, the same for every ``alpha_dot0 != 0``. Grid points with ``alpha_dot0 = 0`` are
dropped (outside D by definition; no steady turn exists there). D, sigma and the
closed-form lean error are those of :mod:`gyrover.control.balance` (called over the
grid, not re-written here).

Tracking (:func:`roa_tracking`): a grid over the start of the contact point ``(x0, y0)``
and the heading ``alpha0``, the robot upright and at rest.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..control.balance import closed_form_lean_error, in_domain_D, steady_turn_gamma_dot
from ..distributed import run_batch
from ..model import SA, SAD, SB, SBD, SGD, SX, SY
from ..scenario import Scenario, load_scenario
from ..tasks import LEAN_TOLERANCE
from .batch import _clean, batch_kwargs, criterion, steps_taken, success

__all__ = ["BALANCE_TOL", "DEFAULT_BALANCE_GRID", "DEFAULT_HEADINGS", "roa_balance",
           "roa_tracking", "default_tracking_axes"]

#: Default convergence tolerance on |beta(T) - pi/2| [rad]: the balance task's.
BALANCE_TOL = LEAN_TOLERANCE
HALF_PI = 0.5 * math.pi


#: Default axes of :func:`roa_balance`: beta0 - pi/2, beta_dot0, alpha_dot0 (no zero).
DEFAULT_BALANCE_GRID: tuple[np.ndarray, np.ndarray, np.ndarray] = (
    np.linspace(-1.2, 1.2, 25), np.linspace(-2.0, 2.0, 25), np.linspace(-2.0, 2.0, 8))
def roa_balance(
    controller: str = "paper",
    *,
    beta0_offset: Sequence[float] | np.ndarray | None = None,
    beta_dot0: Sequence[float] | np.ndarray | None = None,
    alpha_dot0: Sequence[float] | np.ndarray | None = None,
    duration: float | None = None,
    tol: float = BALANCE_TOL,
    overrides: Mapping[str, Any] | None = None,
    seed: int = 0,
    dask: Any = None,
    chunk_size: int | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Empirical region of attraction of a balance law against the domain D of Prop. 1.

    Parameters
    ----------
    controller : str
        Registered balance controller (``"paper"``).
    beta0_offset, beta_dot0, alpha_dot0 : array_like
        Grid axes: ``beta(0) - pi/2`` [rad], ``beta_dot(0)`` [rad/s], ``alpha_dot(0)``
        [rad/s] (default :data:`DEFAULT_BALANCE_GRID`: 25 x 25 x 8 points over
        [-1.2, 1.2] x [-2, 2] x [-2, 2]). Zero ``alpha_dot0`` values are dropped.
    duration : float, optional
        Run length [s] (default: the scenario's, 15 s).
    tol : float
        Convergence tolerance on ``|beta(T) - pi/2|`` [rad].
    overrides : mapping, optional
        Scenario keys (gains such as ``k1``, model parameters, ``control_period``,
        ``beta_min``, ...), as for ``gyrover run --set``.
    seed : int
        Base seed of the runs (matters only for robots with noise).
    dask : str or distributed.Client, optional
        Run on a Dask cluster (see :func:`gyrover.distributed.run_batch`).
    chunk_size : int, optional
        Runs per chunk.
    progress : bool
        Show a progress bar.

    Returns
    -------
    dict
        ``axes`` (the three grid axes), boolean maps ``converged``, ``fell``, ``in_D`` and
        float maps ``sigma``, ``final_lean_error``, ``gamma_dot0`` (shape
        ``(n_offset, n_beta_dot, n_alpha_dot)``), and ``summary``: counts and fractions
        (fraction of D that converges, how much converges outside D, ...).
    """
    ov = {k: v for k, v in dict(overrides or {}).items()
          if k not in ("beta0", "beta_dot0", "alpha_dot0", "gamma_dot0")}
    sc = load_scenario("balance", controller, overrides=ov)
    A = np.asarray(DEFAULT_BALANCE_GRID[0] if beta0_offset is None else beta0_offset,
                   float).ravel()
    Bd = np.asarray(DEFAULT_BALANCE_GRID[1] if beta_dot0 is None else beta_dot0, float).ravel()
    Ad = np.asarray(DEFAULT_BALANCE_GRID[2] if alpha_dot0 is None else alpha_dot0,
                    float).ravel()
    Ad = Ad[Ad != 0.0]
    if not (A.size and Bd.size and Ad.size):
        raise ValueError("every grid axis needs at least one value (alpha_dot0 != 0)")
    if np.any(np.abs(A) >= HALF_PI):
        raise ValueError("beta0 - pi/2 must lie in (-pi/2, pi/2)")
    a, b, ad = np.meshgrid(A, Bd, Ad, indexing="ij")
    beta0 = HALF_PI + a
    gd = steady_turn_gamma_dot(sc.params, beta0, ad)
    sg, inD = in_domain_D(sc.params, beta0, ad, b, gd)
    n = a.size
    s0 = np.repeat(sc.s0[None], n, 0)
    s0[:, SB], s0[:, SAD], s0[:, SBD], s0[:, SGD] = (beta0.ravel(), ad.ravel(), b.ravel(),
                                                      gd.ravel())
    kw = batch_kwargs(sc, duration)
    t0 = time.perf_counter()
    r = run_batch(sc.controller, s0, dask=dask, chunk_size=chunk_size, base_seed=seed,
                  progress=progress, description="roa balance", **kw)
    wall = time.perf_counter() - t0
    shape = a.shape
    conv = success(sc, r, lean_tolerance=tol).reshape(shape)
    fell = r.fell.reshape(shape)
    e_end = (r.final_state[:, SB] - HALF_PI).reshape(shape)
    # Prop. 1's own closed-form lean (k1 = 1, beta_ddot(0) = 0): starts of D whose lean
    # excursion reaches the simulator's fall threshold beta_min although it stays in (0, pi)
    reach = None
    if sc.gains.model_dump().get("k1", 1.0) == 1.0:
        tt = np.linspace(0.0, kw["duration"], 3001)
        ecf = closed_form_lean_error(tt[None, None, :], a[..., :1], b[..., :1], 0.0)
        reach = np.broadcast_to(np.abs(ecf).max(axis=-1, keepdims=True)
                                >= HALF_PI - kw["beta_min"], a.shape)
    nD, nout = int(inD.sum()), int((~inD).sum())
    n_conv = int(conv.sum())
    cin, cout = int((conv & inD).sum()), int((conv & ~inD).sum())
    summary = {
        "task": "balance",
        "controller": controller,
        "criterion": criterion(sc, kw["duration"], lean_tolerance=tol),
        "gamma_dot0": "steady turn (beta_ddot(0) = 0)",
        "duration": kw["duration"],
        "control_period": kw["control_period"],
        "realism": sc.values.get("realism", "ideal"),
        "beta_min": kw["beta_min"],
        "tol": tol,
        "gains": sc.gains.model_dump(),
        "grid": {"beta0_offset": [float(A[0]), float(A[-1]), int(A.size)],
                 "beta_dot0": [float(Bd[0]), float(Bd[-1]), int(Bd.size)],
                 "alpha_dot0": [float(Ad[0]), float(Ad[-1]), int(Ad.size)]},
        "n_runs": int(n),
        "n_in_D": nD,
        "n_converged": n_conv,
        "n_converged_in_D": cin,
        "n_in_D_not_converged": nD - cin,
        "fraction_of_D_converged": _clean(cin / nD) if nD else None,
        "n_converged_outside_D": cout,
        "fraction_outside_D_converged": _clean(cout / nout) if nout else None,
        "share_of_converged_outside_D": _clean(cout / n_conv) if n_conv else None,
        "converged_to_D_ratio": _clean(n_conv / nD) if nD else None,
        "fraction_of_D_converged_by_alpha_dot0": {
            f"{v:.6g}": _clean(float((conv[..., k] & inD[..., k]).sum() / inD[..., k].sum()))
            if inD[..., k].any() else None for k, v in enumerate(Ad)},
        "n_fell": int(fell.sum()),
        "n_fell_in_D": int((fell & inD).sum()),
        "n_in_D_closed_form_reaches_beta_min": (None if reach is None
                                                else int((reach & inD).sum())),
        "wall_time_s": wall,
        "trajectory_steps_per_s": steps_taken(r, kw["duration"], kw["control_period"]) / wall,
    }
    return {
        "axes": {"beta0_offset": A, "beta_dot0": Bd, "alpha_dot0": Ad},
        "converged": conv, "fell": fell, "in_D": inD, "sigma": sg,
        "final_lean_error": e_end, "gamma_dot0": gd, "summary": summary,
    }


# ----------------------------------------------------------------- tracking ROA map
def default_tracking_axes(task: str, sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Default start grid (x0, y0) of :func:`roa_tracking`: 13 x 13 points over +-6 m
    around the goal (position) or +-3 m (line, route)."""
    v = sc.values
    cx, cy = float(v.get("goal_x") or 0.0), float(v.get("goal_y") or 0.0)
    w = 6.0 if task == "position" else 3.0
    return np.linspace(cx - w, cx + w, 13), np.linspace(cy - w, cy + w, 13)


DEFAULT_HEADINGS: tuple[float, ...] = (-math.pi, -HALF_PI, 0.0, HALF_PI)


def roa_tracking(
    task: str,
    controller: str = "improved",
    *,
    x0: Sequence[float] | np.ndarray | None = None,
    y0: Sequence[float] | np.ndarray | None = None,
    alpha0: Sequence[float] | np.ndarray = DEFAULT_HEADINGS,
    duration: float | None = None,
    overrides: Mapping[str, Any] | None = None,
    seed: int = 0,
    dask: Any = None,
    chunk_size: int | None = None,
    progress: bool = False,
    stop_at_goal: bool = False,
) -> dict[str, Any]:
    """Success map of a tracking law over the start position and heading.

    Parameters
    ----------
    task : str
        ``"position"``, ``"line"`` (or any task with a goal distance).
    controller : str
        Registered controller of that task.
    x0, y0 : array_like, optional
        Grid of the start contact point [m] (default: 13 points over +-6 m around the
        goal for position, +-3 m for line).
    alpha0 : array_like
        Start headings [rad] (default -pi, -pi/2, 0, pi/2).
    duration, overrides, seed, dask, chunk_size, progress
        As for :func:`roa_balance` (``overrides`` may set goal/line keys, gains, ...).
    stop_at_goal : bool
        End each run at its first sample within the goal tolerance (faster; success then
        means reaching the goal without falling *before* it, not over the whole run).

    Returns
    -------
    dict
        ``axes`` (x0, y0, alpha0), maps ``success``, ``fell`` (bool), ``time_to_goal``,
        ``min_distance`` (shape ``(nx, ny, nh)``) and ``summary``.
    """
    ov = {k: v for k, v in dict(overrides or {}).items() if k not in ("x0", "y0", "alpha0")}
    sc = load_scenario(task, controller, overrides=ov)
    if sc.task.distance is None:
        raise ValueError(f"task {task!r} has no goal distance; use roa_balance")
    dx, dy = default_tracking_axes(task, sc)
    X = dx if x0 is None else np.asarray(x0, float).ravel()
    Y = dy if y0 is None else np.asarray(y0, float).ravel()
    H = np.asarray(alpha0, float).ravel()
    if not (X.size and Y.size and H.size):
        raise ValueError("every grid axis needs at least one value")
    x, y, h = np.meshgrid(X, Y, H, indexing="ij")
    n = x.size
    s0 = np.repeat(sc.s0[None], n, 0)
    s0[:, SX], s0[:, SY], s0[:, SA] = x.ravel(), y.ravel(), h.ravel()
    kw = batch_kwargs(sc, duration)
    t0 = time.perf_counter()
    r = run_batch(sc.controller, s0, dask=dask, chunk_size=chunk_size, base_seed=seed,
                  progress=progress, description=f"roa {task}", stop_at_goal=stop_at_goal,
                  **kw)
    wall = time.perf_counter() - t0
    shape = x.shape
    ok = success(sc, r).reshape(shape)
    ttg = r.time_to_goal.reshape(shape)
    fell = r.fell.reshape(shape)
    good = ttg[ok]
    summary = {
        "task": task,
        "controller": controller,
        "criterion": criterion(sc, kw["duration"], stop_at_goal),
        "stop_at_goal": bool(stop_at_goal),
        "duration": kw["duration"],
        "control_period": kw["control_period"],
        "realism": sc.values.get("realism", "ideal"),
        "ref": [float(v) for v in np.ravel(sc.ref)],
        "gains": sc.gains.model_dump(),
        "grid": {"x0": [float(X[0]), float(X[-1]), int(X.size)],
                 "y0": [float(Y[0]), float(Y[-1]), int(Y.size)],
                 "alpha0": [float(v) for v in H]},
        "n_runs": int(n),
        "n_success": int(ok.sum()),
        "success_rate": float(ok.mean()),
        "success_rate_by_heading": [float(ok[:, :, k].mean()) for k in range(H.size)],
        "n_fell": int(fell.sum()),
        "time_to_goal_mean": _clean(float(good.mean())) if good.size else None,
        "time_to_goal_median": _clean(float(np.median(good))) if good.size else None,
        "time_to_goal_max": _clean(float(good.max())) if good.size else None,
        "wall_time_s": wall,
        "trajectory_steps_per_s": steps_taken(r, kw["duration"], kw["control_period"],
                                              stop_at_goal) / wall,
    }
    return {"axes": {"x0": X, "y0": Y, "alpha0": H}, "success": ok, "fell": fell,
            "time_to_goal": ttg, "min_distance": r.min_distance.reshape(shape),
            "summary": summary}

