"""Statistical studies over batches: regions of attraction, gain sweeps, Monte Carlo.

Every study builds one batch of runs (one row of inputs per run), runs it with
:func:`gyrover.distributed.run_batch` (chunks on all local cores, or on a Dask cluster
with ``dask=ADDRESS``; results identical either way) and reduces the per-run summaries
to maps and rates. Only per-run summaries are kept, so memory stays bounded.

Criteria
--------
Every study uses its task's success criterion (:mod:`gyrover.tasks`; the same one
``gyrover run``, ``robustness`` and the report use): balance, not fallen and
``|beta(T) - pi/2| < lean_tolerance`` at the end (0.02 rad); tracking, not fallen and
within ``goal_tolerance`` of the goal during the run (0.05 m).

Balance region of attraction (:func:`roa_balance`): a grid over ``(beta0 - pi/2,
beta_dot0, alpha_dot0)``; ``gamma_dot0`` is the steady-turn value
(:func:`gyrover.control.balance.steady_turn_gamma_dot`), so ``beta_ddot(0) = 0`` and the
Prop. 1 domain D (``sigma < pi/2``) is a polygon in the ``(beta0 - pi/2, beta_dot0)``
plane, the same for every ``alpha_dot0 != 0``. Grid points with ``alpha_dot0 = 0`` are
dropped (outside D by definition; no steady turn exists there).

Tracking maps (:func:`roa_tracking`): a grid over the start of the contact point
``(x0, y0)`` and the heading ``alpha0``, the robot upright and at rest.

Sweeps (:func:`sweep`): the cartesian grid of the given parameters (gains of the
controller, or true plant parameters ``m R Ix Iz g`` for robustness to model error, the
controller keeping the nominal ones) times ``runs_per_point`` random starts. Starts are
drawn from uniform ranges (``vary``) with the counter-based generator of
:mod:`gyrover._rng` from ``(seed, run index within a point)``: every grid point sees the
same starts (common random numbers), and nothing depends on chunking or workers.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from ._rng import seed_for
from .control.balance import closed_form_lean_error, in_domain_D, sigma, steady_turn_gamma_dot
from .distributed import run_batch
from .sampling import draw_starts
from .scenario import PARAM_KEYS, STATE_KEYS, Scenario, engine_kwargs, load_scenario
from .tasks import LEAN_TOLERANCE

__all__ = [
    "BALANCE_TOL",
    "parse_grid",
    "parse_interval",
    "parse_assignment",
    "batch_kwargs",
    "steps_taken",
    "roa_balance",
    "roa_tracking",
    "sweep",
    "monte_carlo",
    "default_vary",
    "roa_balance_figure",
    "roa_tracking_figure",
    "sweep_figure",
    "reproduce_section",
]

#: Default convergence tolerance on |beta(T) - pi/2| [rad].
BALANCE_TOL = LEAN_TOLERANCE
HALF_PI = 0.5 * math.pi


# --------------------------------------------------------------------------- parsing
def _float(s: str, what: str) -> float:
    try:
        x = float(s)
    except ValueError:
        raise ValueError(f"{what}: expected a number, got {s!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{what}: value must be finite, got {s!r}")
    return x


def parse_grid(spec: str, what: str = "grid") -> np.ndarray:
    """Grid values from ``"lo:hi:n"`` (n points, ends included), ``"v"`` or ``"a,b,c"``.

    Raises ``ValueError`` (one line) for malformed or non-finite specs.
    """
    spec = spec.strip()
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise ValueError(f"{what}: expected LO:HI:N, got {spec!r}")
        lo, hi = _float(parts[0], what), _float(parts[1], what)
        try:
            k = int(parts[2])
        except ValueError:
            raise ValueError(f"{what}: N must be an integer >= 1, got {parts[2]!r}") from None
        if k < 1:
            raise ValueError(f"{what}: N must be an integer >= 1, got {parts[2]!r}")
        if hi < lo:
            raise ValueError(f"{what}: LO must not exceed HI, got {spec!r}")
        if k == 1 and lo != hi:
            raise ValueError(f"{what}: N = 1 needs LO = HI, got {spec!r}")
        return np.linspace(lo, hi, k)
    if not spec:
        raise ValueError(f"{what}: empty value")
    return np.array([_float(p, what) for p in spec.split(",")])


def parse_interval(spec: str, what: str = "interval") -> tuple[float, float]:
    """``"lo:hi"`` -> (lo, hi) with lo <= hi; a single number gives (v, v)."""
    parts = spec.strip().split(":")
    if len(parts) == 1:
        v = _float(parts[0], what)
        return v, v
    if len(parts) != 2:
        raise ValueError(f"{what}: expected LO:HI, got {spec!r}")
    lo, hi = _float(parts[0], what), _float(parts[1], what)
    if hi < lo:
        raise ValueError(f"{what}: LO must not exceed HI, got {spec!r}")
    return lo, hi


def parse_assignment(item: str, what: str = "--param") -> tuple[str, str]:
    """``"NAME=SPEC"`` -> (name, spec)."""
    if "=" not in item:
        raise ValueError(f"{what} expects NAME=VALUE, got {item!r}")
    k, v = item.split("=", 1)
    k = k.strip()
    if not k:
        raise ValueError(f"{what} expects NAME=VALUE, got {item!r}")
    return k, v.strip()


# ---------------------------------------------------------------------- batch helpers
def batch_kwargs(sc: Scenario, duration: float | None = None) -> dict[str, Any]:
    """:func:`gyrover.scenario.engine_kwargs` for a study (sampled control only)."""
    if not sc.sim.control_period > 0:
        raise ValueError("studies run sampled control: control_period must be > 0")
    return engine_kwargs(sc, duration)


def success(sc: Scenario, r, **values: Any) -> np.ndarray:
    """The task's success criterion (:mod:`gyrover.tasks`) over a batch result; ``values``
    override scenario keys (e.g. ``lean_tolerance``)."""
    failed = np.asarray(r.fell) | (np.asarray(r.reason) == "non_finite")
    return sc.task.success(failed, r.final_state, r.time_to_goal, {**sc.values, **values})


def criterion(sc: Scenario, duration: float, stop_at_goal: bool = False, **values: Any) -> str:
    """The task's criterion in words, with the run length and the stop-at-goal rule."""
    text = f"{sc.task.criterion({**sc.values, **values})} (T = {duration:g} s)"
    return text + ("; runs end at the goal" if stop_at_goal else "")


def steps_taken(r, duration: float, control_period: float, stop_at_goal: bool = False) -> int:
    """Trajectory-steps (control samples) a batch actually simulated: fallen runs end at
    their fall, and with ``stop_at_goal`` successful runs at their goal sample."""
    t = np.where(r.fell, r.t_fall, duration)
    if stop_at_goal:
        t = np.where(~r.fell & np.isfinite(r.time_to_goal), r.time_to_goal, t)
    return int(np.sum(np.round(t / control_period)))


def _clean(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


# ------------------------------------------------------------------ balance ROA map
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
    s0[:, 3], s0[:, 5], s0[:, 6], s0[:, 7] = beta0.ravel(), ad.ravel(), b.ravel(), gd.ravel()
    kw = batch_kwargs(sc, duration)
    t0 = time.perf_counter()
    r = run_batch(sc.controller, s0, dask=dask, chunk_size=chunk_size, base_seed=seed,
                  progress=progress, description="roa balance", **kw)
    wall = time.perf_counter() - t0
    shape = a.shape
    conv = success(sc, r, lean_tolerance=tol).reshape(shape)
    fell = r.fell.reshape(shape)
    e_end = (r.final_state[:, 3] - HALF_PI).reshape(shape)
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
def _default_tracking_axes(task: str, sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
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
    dx, dy = _default_tracking_axes(task, sc)
    X = dx if x0 is None else np.asarray(x0, float).ravel()
    Y = dy if y0 is None else np.asarray(y0, float).ravel()
    H = np.asarray(alpha0, float).ravel()
    if not (X.size and Y.size and H.size):
        raise ValueError("every grid axis needs at least one value")
    x, y, h = np.meshgrid(X, Y, H, indexing="ij")
    n = x.size
    s0 = np.repeat(sc.s0[None], n, 0)
    s0[:, 0], s0[:, 1], s0[:, 2] = x.ravel(), y.ravel(), h.ravel()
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


# --------------------------------------------------------------------------- sweeps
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


def _draw_starts(sc: Scenario, vary: Mapping[str, tuple[float, float]], n: int,
                 seed: int) -> np.ndarray:
    return draw_starts(sc.s0, STATE_KEYS, vary, n, seed)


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
            raise ValueError(f"unknown parameter {k!r} for {task}/{controller} (gains: "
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
            from .params import Params

            pm = Params(**{**pnom, **{k: v for k, v in d.items() if k in PARAM_KEYS}})
        except ValidationError as e:
            err = e.errors()[0]
            msg = err.get("msg", str(e)).removeprefix("Value error, ")
            at = ", ".join(f"{k}={v:g}" for k, v in d.items())
            raise ValueError(f"grid point {at}: {msg}") from None
        G[i] = ctrl.gain_vector(gm)
        PP[i] = pm.as_array()
    starts = _draw_starts(sc, vary, R, seed)
    s0 = np.tile(starts, (P, 1))
    pp = np.repeat(PP, R, 0)
    if task == "balance" and "gamma_dot0" not in vary:
        gd = steady_turn_gamma_dot(pp, s0[:, 3], s0[:, 5])
        s0[:, 7] = np.where(np.isfinite(gd), gd, 0.0)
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
        import warnings

        with warnings.catch_warnings():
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


# --------------------------------------------------------------------------- figures
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _edges(v: np.ndarray) -> np.ndarray:
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    m = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - m[0]], m, [2 * v[-1] - m[-1]]])


def _d_boundary(ax, A: np.ndarray, Bd: np.ndarray) -> None:
    aa, bb = np.meshgrid(np.linspace(A[0], A[-1], 300), np.linspace(Bd[0], Bd[-1], 300),
                         indexing="ij")
    ax.contour(aa, bb, sigma(aa, bb, 0.0), levels=[HALF_PI], colors="k", linewidths=1.5)


def roa_balance_figure(result: Mapping[str, Any], path: str | Path) -> Path:
    """Heat maps of :func:`roa_balance`: the fraction of ``alpha_dot0`` values that
    converge at each ``(beta0 - pi/2, beta_dot0)``, and slices at single ``alpha_dot0``,
    each with the boundary of D (sigma = pi/2, black). Returns the PNG path."""
    plt = _plt()
    A, Bd, Ad = (result["axes"][k] for k in ("beta0_offset", "beta_dot0", "alpha_dot0"))
    conv = result["converged"]
    picks = sorted(set(np.linspace(0, Ad.size - 1, min(Ad.size, 3)).round().astype(int)))
    ncol = 1 + len(picks)
    fig, axes = plt.subplots(1, ncol, figsize=(4.2 * ncol, 4.0), squeeze=False)
    axes = axes[0]
    s = result["summary"]
    maps = [(conv.mean(axis=2), f"fraction of {Ad.size} alpha_dot0 values converging")]
    maps += [(conv[:, :, k].astype(float), f"alpha_dot0 = {Ad[k]:.3g} rad/s") for k in picks]
    for ax, (m, title) in zip(axes, maps, strict=True):
        im = ax.pcolormesh(_edges(A), _edges(Bd), m.T, cmap="viridis", vmin=0, vmax=1,
                           shading="flat")
        _d_boundary(ax, A, Bd)
        ax.set_xlabel("beta(0) - pi/2 [rad]")
        ax.set_title(title, fontsize=9)
    axes[0].set_ylabel("beta_dot(0) [rad/s]")
    fig.colorbar(im, ax=list(axes), shrink=0.85, label="converged")
    frac = s["fraction_of_D_converged"]
    fig.suptitle(
        f"balance/{s['controller']}: region of attraction vs D (black: sigma = pi/2). "
        f"D converges: {'n/a' if frac is None else f'{100 * frac:.1f}%'}; converged outside "
        f"D: {s['n_converged_outside_D']} of {s['n_runs'] - s['n_in_D']} starts",
        fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def roa_tracking_figure(result: Mapping[str, Any], path: str | Path) -> Path:
    """Heat maps of :func:`roa_tracking`: success fraction over headings and median time
    to goal at each start (x0, y0), the goal marked. Returns the PNG path."""
    plt = _plt()
    X, Y, H = (result["axes"][k] for k in ("x0", "y0", "alpha0"))
    ok = result["success"]
    ttg = np.where(ok, result["time_to_goal"], np.nan)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        med = np.nanmedian(ttg, axis=2)
    s = result["summary"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    im0 = axes[0].pcolormesh(_edges(X), _edges(Y), ok.mean(axis=2).T, cmap="viridis", vmin=0,
                             vmax=1, shading="flat")
    fig.colorbar(im0, ax=axes[0], label=f"success fraction over {H.size} headings")
    im1 = axes[1].pcolormesh(_edges(X), _edges(Y), med.T, cmap="magma_r", shading="flat")
    fig.colorbar(im1, ax=axes[1], label="median time to goal [s]")
    ref = s.get("ref", [])
    for ax in axes:
        if s["task"] == "position" and len(ref) >= 2:
            ax.plot(ref[0], ref[1], "r*", ms=12, label="goal")
        elif s["task"] == "line" and len(ref) >= 4:
            ax.plot([ref[0], ref[2]], [ref[1], ref[3]], "r-", lw=2, label="line")
        ax.set_xlabel("x0 [m]")
        ax.set_aspect("equal")
    axes[0].set_ylabel("y0 [m]")
    fig.suptitle(f"{s['task']}/{s['controller']}: success {100 * s['success_rate']:.1f}% of "
                 f"{s['n_runs']} starts (T = {s['duration']:g} s)", fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def sweep_figure(result: Mapping[str, Any], path: str | Path) -> Path:
    """Success rate and mean time to goal over the sweep grid (a line plot for one
    parameter, heat maps for two; with more, the first two axes averaged over the rest)."""
    plt = _plt()
    names = list(result["axes"])
    s = result["summary"]
    sr, tg = result["success_rate"], result["time_to_goal_mean"]
    import warnings

    if len(names) > 2:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            extra = tuple(range(2, len(names)))
            sr, tg = sr.mean(axis=extra), np.nanmean(tg, axis=extra)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.0))
    if len(names) == 0:
        axes[0].bar(["all"], [float(sr)])
        axes[1].bar(["all"], [float(tg) if np.isfinite(tg) else 0.0])
    elif len(names) == 1:
        v = result["axes"][names[0]]
        axes[0].plot(v, sr, "o-")
        axes[1].plot(v, tg, "o-")
        for ax in axes:
            ax.set_xlabel(names[0])
        axes[0].set_ylim(-0.02, 1.02)
    else:
        u, w = result["axes"][names[0]], result["axes"][names[1]]
        for ax, m, label, cmap in ((axes[0], sr, "success rate", "viridis"),
                                   (axes[1], tg, "mean time to goal [s]", "magma_r")):
            im = ax.pcolormesh(_edges(u), _edges(w), np.asarray(m).T, cmap=cmap,
                               shading="flat", **({"vmin": 0, "vmax": 1} if cmap == "viridis"
                                                  else {}))
            fig.colorbar(im, ax=ax, label=label)
            ax.set_xlabel(names[0])
            ax.set_ylabel(names[1])
    axes[0].set_title("success rate", fontsize=9)
    axes[1].set_title("mean time to goal (successful runs) [s]", fontsize=9)
    fig.suptitle(f"sweep {s['task']}/{s['controller']}: {s['n_points']} points x "
                 f"{s['runs_per_point']} runs" + (" (axes 3+ averaged)" if len(names) > 2
                                                  else ""), fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


# ---------------------------------------------------------------- report section
def reproduce_section(out: str | Path, quick: bool = False, progress=None):
    """One region-of-attraction map per task, as a :class:`gyrover.report.Section`.

    For ``gyrover reproduce``: balance (Prop. 1 vs D), position and line (the
    ``improved`` controllers when registered, else ``paper``). ``progress`` is called
    after each map.
    """
    from .control import UnknownControllerError, get_controller
    from .report import Section

    out = Path(out)
    sec = Section("Regions of attraction (batched runs)")
    if quick:
        rb = roa_balance(beta0_offset=np.linspace(-1.0, 1.0, 9),
                         beta_dot0=np.linspace(-1.5, 1.5, 9), alpha_dot0=[-1.0, 0.5],
                         duration=6.0)
    else:
        rb = roa_balance()
    s = rb["summary"]
    f = roa_balance_figure(rb, out / "roa_balance.png")
    frac = s["fraction_of_D_converged"]
    sec.text(
        f"Prop. 1 (balance/{s['controller']}, 1 ms sampled control) from "
        f"{s['n_runs']} starts on a grid of beta(0) - pi/2, beta_dot(0) and alpha_dot(0), "
        f"gamma_dot(0) of the steady turn; converged = {s['criterion']}. "
        f"{s['n_in_D']} starts lie in D (sigma < pi/2); "
        f"{'none' if frac is None else f'{100 * frac:.1f}%'} of them converge "
        f"({s['n_in_D_not_converged']} do not, {s['n_fell_in_D']} fall). Outside D, "
        f"{s['n_converged_outside_D']} of {s['n_runs'] - s['n_in_D']} starts converge too: "
        f"D is sufficient, not necessary."
    )
    by_ad = ", ".join(f"{float(k):+.2f}: {'-' if v is None else f'{100 * v:.0f}%'}"
                      for k, v in s["fraction_of_D_converged_by_alpha_dot0"].items())
    sec.text(f"Fraction of D that converges, by alpha_dot(0) [rad/s]: {by_ad}.")
    bad = np.argwhere(rb["in_D"] & ~rb["converged"])
    if len(bad):
        from .control import get_controller as _gc
        from .params import Params as _P
        from .sim import simulate

        i, j, k = bad[len(bad) // 2]
        A, Bd, Ad = (rb["axes"][n] for n in ("beta0_offset", "beta_dot0", "alpha_dot0"))
        s0 = [0.0, 0.0, 0.0, HALF_PI + A[i], 0.0, Ad[k], Bd[j], rb["gamma_dot0"][i, j, k]]
        fine = simulate(_gc("balance", s["controller"]), s0, plant_params=_P(),
                        duration=s["duration"], control_period=1e-4, max_step=1e-4,
                        record_period=0.1)
        e_end = abs(fine["beta"][-1] - HALF_PI)
        ok = not fine.fell and e_end < s["tol"]
        sec.text(
            f"Check of one start of D that does not converge with 1 ms control (beta(0) - "
            f"pi/2 = {A[i]:.3g}, beta_dot(0) = {Bd[j]:.3g}, alpha_dot(0) = {Ad[k]:.3g}, "
            f"gamma_dot(0) = {rb['gamma_dot0'][i, j, k]:.3g} rad/s): with the law sampled "
            f"every 0.1 ms it {'converges' if ok else 'does not converge either'} "
            f"(final |beta - pi/2| = {e_end:.1e} rad"
            f"{', fell' if fine.fell else ''}). "
            + ("The starts of D that fail at 1 ms are a sampling effect (small alpha_dot(0) "
               "means a large steady-turn wheel rate), not a counterexample to Prop. 1."
               if ok else ""))
    sec.figure(f, "Balance: converged starts (colour) against the domain D of Prop. 1 "
                  "(inside the black polygon, sigma = pi/2).")
    rows = [["balance", s["controller"], s["n_runs"], s["n_converged"] / s["n_runs"],
             s["wall_time_s"]]]
    if progress:
        progress()
    for task in ("position", "line"):
        name = None
        for cand in ("improved", "paper"):
            try:
                get_controller(task, cand)
                name = cand
                break
            except UnknownControllerError:
                continue
        if name is None:
            continue
        if quick:
            sc = load_scenario(task, name)
            X, Y = _default_tracking_axes(task, sc)
            rt = roa_tracking(task, name, x0=X[::4], y0=Y[::4], alpha0=[0.0, math.pi / 2],
                              duration=20.0)
        else:
            rt = roa_tracking(task, name)
        st = rt["summary"]
        f = roa_tracking_figure(rt, out / f"roa_{task}.png")
        sec.figure(f, f"{task}/{name}: success over the start position (fraction of "
                      f"{len(st['grid']['alpha0'])} headings) and median time to goal; "
                      f"{st['criterion']}.")
        rows.append([task, name, st["n_runs"], st["success_rate"], st["wall_time_s"]])
        if progress:
            progress()
    sec.table(["task", "controller", "runs", "success rate", "wall time [s]"], rows)
    return sec
