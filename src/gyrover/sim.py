"""Simulation engine: plant + controller, continuous or sampled, with fall detection.

One engine serves every task:

* **continuous control** (``control_period = 0``): the law is evaluated inside scipy's
  adaptive ``solve_ivp`` (DOP853, tight tolerances). For verification.
* **sampled control** (``control_period > 0``): the law is sampled every
  ``control_period`` seconds and its output held (zero-order hold) while the plant is
  integrated with classical RK4 at a step of at most ``max_step``. For realism, and for
  batches: :func:`simulate_batch` runs N independent runs at once (each with its own
  initial state, parameters, gains and reference), vectorised over the batch.

A run *falls* when beta leaves ``(beta_min, pi - beta_min)`` (or the state stops being
finite); it then stops (in a batch its state is frozen) and ``t_fall`` is reported.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from .control.base import Controller
from .model import STATE_NAMES, torque_deriv_k, velocity_deriv_k
from .params import Params

__all__ = ["Result", "BatchResult", "simulate", "simulate_batch", "COLUMNS", "DEFAULT_BETA_MIN"]

#: Columns of a trajectory (x, y: the contact point A; u1, u2: the applied plant input).
COLUMNS: tuple[str, ...] = ("t", *STATE_NAMES, "u1", "u2")
#: Default fall threshold: the shell touches the ground at about this lean from the floor.
DEFAULT_BETA_MIN = 0.3


def plant_deriv(plant: str) -> Callable:
    """The derivative kernel of a plant type (``"torque"``: eq. 1, ``"velocity"``: eq. 18)."""
    if plant == "torque":
        return torque_deriv_k
    if plant == "velocity":
        return velocity_deriv_k
    raise ValueError(f"unknown plant {plant!r}")


@dataclass
class Result:
    """One simulated run: a trajectory with named columns and what happened."""

    t: np.ndarray
    data: np.ndarray  #: shape (T, len(columns)); column 0 is t
    columns: tuple[str, ...]
    fell: bool
    t_fall: float | None
    meta: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(f"no column {name!r}; columns are {', '.join(self.columns)}") from None

    @property
    def final_state(self) -> dict[str, float]:
        return {n: float(self[n][-1]) for n in STATE_NAMES}

    def to_csv(self, path) -> None:
        """Write the trajectory with a header row, at full float precision."""
        np.savetxt(path, self.data, delimiter=",", header=",".join(self.columns),
                   comments="", fmt="%.17g")


@dataclass
class BatchResult:
    """Per-run outcomes of :func:`simulate_batch` (arrays of length N)."""

    final_state: np.ndarray  #: (N, 8)
    fell: np.ndarray  #: (N,) bool
    t_fall: np.ndarray  #: (N,) nan where the run did not fall
    max_abs_lean_error: np.ndarray  #: (N,)
    min_distance: np.ndarray  #: (N,) smallest goal distance seen (nan without a goal)
    time_to_goal: np.ndarray  #: (N,) first sample time within tolerance (nan if never)
    final_input: np.ndarray  #: (N, 2)
    trajectory: np.ndarray | None = None  #: (T, N, 11) when recorded
    t: np.ndarray | None = None


def _as_batch(x, n: int, width: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = np.broadcast_to(a, (n, a.shape[0]))
    if a.shape != (n, width):
        raise ValueError(f"{name} must have shape ({n}, {width}) or ({width},), got {a.shape}")
    return np.ascontiguousarray(a.T)


def _rk4(deriv, p, s, u, h, k1, k2, k3, k4):
    deriv(p, s, u, k1)
    deriv(p, s + 0.5 * h * k1, u, k2)
    deriv(p, s + 0.5 * h * k2, u, k3)
    deriv(p, s + h * k3, u, k4)
    return s + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def simulate_batch(
    controller: Controller,
    s0: np.ndarray,
    *,
    plant_params: np.ndarray,
    ctrl_params: np.ndarray | None = None,
    gains: np.ndarray | None = None,
    ref: np.ndarray | None = None,
    duration: float,
    control_period: float = 1e-3,
    max_step: float = 1e-3,
    beta_min: float = DEFAULT_BETA_MIN,
    distance: Callable | None = None,
    goal_tolerance: float = 0.05,
    record_period: float | None = None,
) -> BatchResult:
    """Run N sampled closed loops at once (numpy, vectorised over the batch).

    Parameters
    ----------
    controller : Controller
        The law; its ``plant`` selects eq. (1) or eq. (18).
    s0 : array, shape (N, 8)
        Initial states (:data:`gyrover.model.STATE_NAMES`).
    plant_params, ctrl_params : array, shape (N, 5) or (5,)
        True and controller-assumed physical parameters (default: equal).
    gains, ref : array, shape (N, k) or (k,)
        Gain vectors and task references.
    distance : kernel ``distance(s, ref) -> d``, optional
        Goal distance, monitored at every control sample.
    record_period : float, optional
        If given, record the trajectory every ``record_period`` s (rounded to samples).
    """
    s0 = np.atleast_2d(np.asarray(s0, dtype=float))
    n = s0.shape[0]
    if not control_period > 0:
        raise ValueError("simulate_batch needs control_period > 0")
    s = _as_batch(s0, n, 8, "s0").copy()
    pp = _as_batch(plant_params, n, 5, "plant_params")
    pc = pp if ctrl_params is None else _as_batch(ctrl_params, n, 5, "ctrl_params")
    g_ = controller.gain_vector() if gains is None else gains
    g = _as_batch(np.atleast_1d(g_), n, np.atleast_1d(g_).shape[-1], "gains")
    r_ = np.zeros(1) if ref is None else np.atleast_1d(ref)
    rf = _as_batch(r_, n, r_.shape[-1], "ref")
    deriv = plant_deriv(controller.plant)
    velocity = controller.plant == "velocity"

    n_ctrl = int(round(duration / control_period))
    n_sub = max(1, math.ceil(control_period / max_step - 1e-9))
    h = control_period / n_sub
    rec_every = None if record_period is None else max(1, int(round(record_period / control_period)))

    cs = np.zeros((controller.n_memory, n))
    u = np.zeros((2, n))
    k1, k2, k3, k4 = (np.empty_like(s) for _ in range(4))
    alive = np.ones(n, dtype=bool)
    t_fall = np.full(n, np.nan)
    max_lean = np.zeros(n)
    dmin = np.full(n, np.nan)
    t_goal = np.full(n, np.nan)
    rows: list[np.ndarray] = []
    times: list[float] = []

    def monitor(t: float) -> None:
        np.maximum(max_lean, np.abs(s[3] - 0.5 * np.pi), out=max_lean)
        if distance is not None:
            d = distance(s, rf)
            np.fmin(dmin, d, out=dmin)
            hit = np.isnan(t_goal) & (d <= goal_tolerance)
            t_goal[hit] = t

    def record(t: float) -> None:
        times.append(t)
        rows.append(np.concatenate([np.full((1, n), t), s, u]).T.copy())

    with np.errstate(all="ignore"):
        controller.init(s, pc, g, rf, cs)
        for k in range(n_ctrl):
            t = k * control_period
            u_new = u.copy()
            controller.law(t, s, pc, g, rf, cs, u_new)
            u[:, alive] = u_new[:, alive]
            if velocity:
                s[5, alive] = u[0, alive]
                s[7, alive] = u[1, alive]
            monitor(t)
            if rec_every is not None and k % rec_every == 0:
                record(t)
            s_new = s
            for _ in range(n_sub):
                s_new = _rk4(deriv, pp, s_new, u, h, k1, k2, k3, k4)
            fallen = alive & ~(
                (s_new[3] > beta_min) & (s_new[3] < np.pi - beta_min)
                & np.all(np.isfinite(s_new), axis=0)
            )
            ok = alive & ~fallen
            s[:, ok] = s_new[:, ok]
            t_fall[fallen] = t + control_period
            alive &= ~fallen
            if not alive.any():
                break
        t_end = n_ctrl * control_period if alive.any() else float(np.nanmax(t_fall))
        monitor(t_end)
        if rec_every is not None:
            record(t_end)
    traj = np.stack(rows) if rows else None
    return BatchResult(
        final_state=s.T.copy(), fell=~alive, t_fall=t_fall, max_abs_lean_error=max_lean,
        min_distance=dmin, time_to_goal=t_goal, final_input=u.T.copy(), trajectory=traj,
        t=np.array(times) if rows else None,
    )


def simulate(
    controller: Controller,
    s0: np.ndarray,
    *,
    plant_params: Params,
    ctrl_params: Params | None = None,
    gains=None,
    ref: np.ndarray | None = None,
    duration: float = 15.0,
    control_period: float = 1e-3,
    max_step: float = 1e-3,
    beta_min: float = DEFAULT_BETA_MIN,
    record_period: float = 0.01,
    rtol: float = 1e-11,
    atol: float = 1e-12,
    distance: Callable | None = None,
    goal_tolerance: float = 0.05,
) -> Result:
    """Simulate one closed loop and return its trajectory.

    ``control_period = 0`` evaluates the law continuously inside ``solve_ivp``
    (DOP853 at ``rtol``/``atol``); otherwise the law is sampled with zero-order hold and
    the plant integrated with RK4 (the engine of :func:`simulate_batch`, N = 1).

    ``meta`` of the result holds ``max_abs_lean_error`` and, with a ``distance`` kernel,
    ``time_to_goal`` (first control sample, or trajectory row when continuous, within
    ``goal_tolerance``; None if never).
    """
    s0 = np.asarray(s0, dtype=float).reshape(8)
    ctrl_params = ctrl_params or plant_params
    gvec = controller.gain_vector(gains)
    rvec = np.zeros(1) if ref is None else np.atleast_1d(np.asarray(ref, dtype=float))
    pp, pc = plant_params.as_array(), ctrl_params.as_array()
    meta = {"control_period": control_period, "plant": controller.plant}
    if control_period > 0:
        b = simulate_batch(
            controller, s0[None], plant_params=pp, ctrl_params=pc, gains=gvec, ref=rvec,
            duration=duration, control_period=control_period, max_step=max_step,
            beta_min=beta_min, record_period=record_period, distance=distance,
            goal_tolerance=goal_tolerance,
        )
        traj = b.trajectory[:, 0, :]
        fell = bool(b.fell[0])
        tg = float(b.time_to_goal[0])
        meta.update(max_abs_lean_error=float(b.max_abs_lean_error[0]),
                    time_to_goal=None if math.isnan(tg) else tg)
        return Result(traj[:, 0], traj, COLUMNS, fell, float(b.t_fall[0]) if fell else None, meta)
    if controller.extra.get("stateful", False):
        raise ValueError(f"controller {controller.name!r} keeps memory; use control_period > 0")
    res = _simulate_continuous(
        controller, s0, pp, pc, gvec, rvec, duration, beta_min, record_period, rtol, atol, meta
    )
    meta["max_abs_lean_error"] = float(np.max(np.abs(res["beta"] - 0.5 * np.pi)))
    meta["time_to_goal"] = None
    if distance is not None:
        d = distance(np.ascontiguousarray(res.data[:, 1:9].T), rvec)
        hit = np.flatnonzero(d <= goal_tolerance)
        meta["time_to_goal"] = float(res.t[hit[0]]) if hit.size else None
    return res


def _simulate_continuous(controller, s0, pp, pc, g, rf, duration, beta_min, record_period,
                         rtol, atol, meta) -> Result:
    deriv = plant_deriv(controller.plant)
    cs = np.zeros(controller.n_memory)
    controller.init(s0, pc, g, rf, cs)
    u = np.zeros(2)
    ds = np.zeros(8)

    def inputs(t, y):
        controller.law(t, y, pc, g, rf, cs, u)
        return u

    def rhs(t, y):
        deriv(pp, y, inputs(t, y), ds)
        return ds.copy()

    def low(t, y):
        return y[3] - beta_min

    def high(t, y):
        return np.pi - beta_min - y[3]

    low.terminal = high.terminal = True
    t_eval = np.arange(0.0, duration, record_period)
    t_eval = np.append(t_eval[t_eval < duration - 1e-12], duration)
    with np.errstate(all="ignore"):
        sol = solve_ivp(rhs, (0.0, duration), s0, method="DOP853", t_eval=t_eval,
                        events=(low, high), rtol=rtol, atol=atol)
    if sol.status == -1:
        raise RuntimeError(f"integration failed: {sol.message}")
    t, Y = sol.t, sol.y.T
    fell = sol.status == 1
    if fell:
        te = float(np.concatenate(sol.t_events).min())
        ye = np.concatenate([y for y in sol.y_events if len(y)])[0]
        t, Y = np.append(t, te), np.vstack([Y, ye])
    U = np.array([inputs(ti, yi).copy() for ti, yi in zip(t, Y, strict=True)])
    if controller.plant == "velocity":
        Y = Y.copy()
        Y[:, 5], Y[:, 7] = U[:, 0], U[:, 1]
    data = np.column_stack([t, Y, U])
    return Result(t, data, COLUMNS, fell, float(t[-1]) if fell else None, meta)
