"""Sweeps: success rate over a grid of gains or plant parameters, times random starts.

:func:`sweep` runs the cartesian grid of the given parameters (gains of the controller,
or true plant parameters ``m R Ix Iz g`` for robustness to model error, the controller
keeping the nominal ones) times ``runs_per_point`` random starts. Starts are drawn by the
one start sampler (:func:`gyrover.studies.sampling.draw_starts`, counter-based, from
``(seed, run index within a point)``): every grid point sees the same starts (common
random numbers), and nothing depends on chunking or workers. Each run is judged by its
task's success criterion (:func:`gyrover.studies.batch.success`).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping, Sequence
from itertools import product
from typing import Any

import numpy as np
from pydantic import ValidationError

from .._hints import did_you_mean
from .._rng import seed_for
from ..control.balance import steady_turn_gamma_dot
from ..distributed import run_batch
from ..model import SAD, SB, SGD
from ..params import Params
from ..scenario import PARAM_KEYS, STATE_KEYS, Scenario, load_scenario
from .batch import batch_kwargs, criterion, steps_taken, success
from .roa import BALANCE_TOL
from .sampling import draw_starts

__all__ = ["default_vary", "sweep", "monte_carlo"]

HALF_PI = 0.5 * math.pi


def default_vary(task: str, sc: Scenario | None = None) -> dict[str, tuple[float, float]]:
    """Default uniform start ranges of :func:`sweep` / :func:`monte_carlo` per task."""
    if task == "balance":
        return {"beta0": (HALF_PI - 0.3, HALF_PI + 0.3), "beta_dot0": (-0.3, 0.3),
                "alpha_dot0": (0.2, 1.0)}
    v = sc.values if sc is not None else {}
    cx, cy = float(v.get("goal_x") or 0.0), float(v.get("goal_y") or 0.0)
    if task == "position":
        return {"x0": (cx - 5.0, cx + 5.0), "y0": (cy - 5.0, cy + 5.0),
                "alpha0": (-math.pi, math.pi)}
    if task == "line":
        return {"x0": (-1.0, 1.0), "y0": (-1.5, 1.5), "alpha0": (-HALF_PI, HALF_PI)}
    return {"x0": (-1.0, 1.0), "y0": (-1.0, 1.0), "alpha0": (-math.pi, math.pi)}


def sweep(
    task: str,
    controller: str = "paper",
    params: Mapping[str, Sequence[float] | np.ndarray] | None = None,
    *,
    runs_per_point: int = 100,
    vary: Mapping[str, tuple[float, float]] | None = None,
    duration: float | None = None,
    tol: float = BALANCE_TOL,
    overrides: Mapping[str, Any] | None = None,
    seed: int = 0,
    dask: Any = None,
    chunk_size: int | None = None,
    progress: bool = False,
    stop_at_goal: bool = False,
) -> dict[str, Any]:
    """Success rate and time to goal over a grid of gains or plant parameters.

    Parameters
    ----------
    task : str
        ``"balance"``, ``"position"``, ``"line"``, ``"route"``.
    controller : str
        Registered controller of the task.
    params : mapping name -> values, optional
        Grid axes (cartesian product). Names are the controller's gains (e.g. ``k3``,
        ``k4``) or the true plant parameters ``m R Ix Iz g`` (robustness: the controller
        keeps the scenario's nominal values). Empty: one point (a Monte Carlo run).
    runs_per_point : int
        Random starts per grid point (the same starts at every point).
    vary : mapping state key -> (lo, hi), optional
        Uniform start ranges (keys ``x0 ... gamma_dot0``), default :func:`default_vary`.
        For balance, ``gamma_dot0`` is the steady-turn value unless varied.
    duration, tol, overrides, seed, dask, chunk_size, progress
        As for :func:`roa_balance`.
    stop_at_goal : bool
        Tracking tasks: as for :func:`roa_tracking`.

    Returns
    -------
    dict
        ``axes`` (name -> values, in order), maps over the grid ``success_rate``,
        ``fell_rate``, ``time_to_goal_mean``, ``time_to_goal_median`` (NaN where no run
        succeeded, and for balance, which has no goal), ``max_lean_mean``, and ``summary``.
    """
    params = {k: np.asarray(v, float).ravel() for k, v in dict(params or {}).items()}
    sc = load_scenario(task, controller, overrides=dict(overrides or {}))
    ctrl = sc.controller
    gain_names = list(ctrl.gains.model_fields)
    for k, v in params.items():
        if k not in gain_names and k not in PARAM_KEYS:
            raise ValueError(f"unknown parameter {k!r} for {task}/{controller}"
                             f"{did_you_mean(k, [*gain_names, *PARAM_KEYS])} (gains: "
                             f"{', '.join(gain_names)}; plant: {', '.join(PARAM_KEYS)})")
        if v.size == 0 or not np.all(np.isfinite(v)):
            raise ValueError(f"{k}: values must be finite")
    if runs_per_point < 1:
        raise ValueError("runs_per_point must be >= 1")
    if stop_at_goal and sc.task.distance is None:
        raise ValueError(f"task {task!r} has no goal: stop_at_goal applies to tracking tasks")
    vary = dict(default_vary(task, sc) if vary is None else vary)
    for k, (lo, hi) in vary.items():
        if k not in STATE_KEYS:
            raise ValueError(f"unknown start key {k!r} (choose from {', '.join(STATE_KEYS)})")
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"{k}: need finite LO <= HI")
    names = list(params)
    points = list(product(*(params[k] for k in names))) if names else [()]
    P, R = len(points), int(runs_per_point)
    base_gains = sc.gains.model_dump()
    pnom = sc.params.model_dump()
    G = np.empty((P, len(gain_names)))
    PP = np.empty((P, 5))
    for i, pt in enumerate(points):
        d = dict(zip(names, pt, strict=True))
        try:
            gm = ctrl.gains(**{**base_gains, **{k: v for k, v in d.items() if k in gain_names}})
            pm = Params(**{**pnom, **{k: v for k, v in d.items() if k in PARAM_KEYS}})
        except ValidationError as e:
            err = e.errors()[0]
            msg = err.get("msg", str(e)).removeprefix("Value error, ")
            at = ", ".join(f"{k}={v:g}" for k, v in d.items())
            raise ValueError(f"grid point {at}: {msg}") from None
        G[i] = ctrl.gain_vector(gm)
        PP[i] = pm.as_array()
    starts = draw_starts(sc.s0, STATE_KEYS, vary, R, seed)
    s0 = np.tile(starts, (P, 1))
    pp = np.repeat(PP, R, 0)
    if task == "balance" and "gamma_dot0" not in vary:
        gd = steady_turn_gamma_dot(pp, s0[:, SB], s0[:, SAD])
        s0[:, SGD] = np.where(np.isfinite(gd), gd, 0.0)
    kw = batch_kwargs(sc, duration)
    kw["plant_params"] = pp
    kw["ctrl_params"] = sc.params.as_array()
    kw["gains"] = np.repeat(G, R, 0)
    seeds = np.tile(seed_for(seed, np.arange(R)), P)
    t0 = time.perf_counter()
    r = run_batch(ctrl, s0, dask=dask, chunk_size=chunk_size, seeds=seeds, progress=progress,
                  description=f"sweep {task}", stop_at_goal=stop_at_goal, **kw)
    wall = time.perf_counter() - t0
    ok = success(sc, r, lean_tolerance=tol).reshape(P, R)
    ttg = np.where(ok, r.time_to_goal.reshape(P, R), np.nan)
    shape = tuple(params[k].size for k in names)
    with np.errstate(all="ignore"):
        with warnings.catch_warnings():  # all-NaN rows: no run of that point succeeded
            warnings.simplefilter("ignore", RuntimeWarning)
            ttg_mean = np.nanmean(ttg, axis=1)
            ttg_med = np.nanmedian(ttg, axis=1)
    res = {
        "axes": {k: params[k] for k in names},
        "success_rate": ok.mean(axis=1).reshape(shape),
        "fell_rate": r.fell.reshape(P, R).mean(axis=1).reshape(shape),
        "time_to_goal_mean": ttg_mean.reshape(shape),
        "time_to_goal_median": ttg_med.reshape(shape),
        "max_lean_mean": r.max_abs_lean_error.reshape(P, R).mean(axis=1).reshape(shape),
    }
    best = int(np.argmax(res["success_rate"].ravel()))
    n = P * R
    res["summary"] = {
        "task": task,
        "controller": controller,
        "criterion": criterion(sc, kw["duration"], stop_at_goal, lean_tolerance=tol),
        "stop_at_goal": bool(stop_at_goal),
        "params": {k: [float(x) for x in params[k]] for k in names},
        "vary": {k: [float(lo), float(hi)] for k, (lo, hi) in vary.items()},
        "runs_per_point": R,
        "n_points": P,
        "n_runs": n,
        "duration": kw["duration"],
        "control_period": kw["control_period"],
        "realism": sc.values.get("realism", "ideal"),
        "seed": seed,
        "success_rate_overall": float(ok.mean()),
        "best_point": {k: float(v) for k, v in zip(names, points[best], strict=True)},
        "best_success_rate": float(res["success_rate"].ravel()[best]),
        "wall_time_s": wall,
        "trajectory_steps_per_s": steps_taken(r, kw["duration"], kw["control_period"],
                                              stop_at_goal) / wall,
    }
    return res


def monte_carlo(task: str, controller: str = "paper", *, runs: int = 1000,
                **kwargs: Any) -> dict[str, Any]:
    """Success rate over ``runs`` random starts (a :func:`sweep` with no grid)."""
    return sweep(task, controller, {}, runs_per_point=runs, **kwargs)

