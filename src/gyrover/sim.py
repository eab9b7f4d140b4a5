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

from ._jit import kernel
from .control.base import Controller
from .model import STATE_NAMES, torque_deriv_k, velocity_deriv_k
from .params import Params

__all__ = [
    "Result", "BatchResult", "Robot", "ideal_robot", "simulate", "simulate_batch", "COLUMNS",
    "DEFAULT_BETA_MIN",
]

#: Columns of a trajectory (x, y: the contact point A; u1, u2: the applied plant input).
COLUMNS: tuple[str, ...] = ("t", *STATE_NAMES, "u1", "u2")
#: Default fall threshold: the shell touches the ground at about this lean from the floor.
DEFAULT_BETA_MIN = 0.3


@kernel
def _ideal_torque_deriv(pp, hp, s, u, ds):
    torque_deriv_k(pp, s, u, ds)


@kernel
def _ideal_velocity_deriv(pp, hp, s, u, ds):
    velocity_deriv_k(pp, s, u, ds)


@kernel
def _hold_nothing(t, s, u, hp):
    return


@kernel
def _hold_rates(t, s, u, hp):
    # eq. (18): the rates are the commands, exactly and at once
    s[5] = u[0]
    s[7] = u[1]


@kernel
def _observe_exact(t, k, s, hp, seed, em, sh):
    for j in range(8):
        sh[j] = s[j]


@kernel
def _no_disturbance(t0, t1, s, hp):
    return


@dataclass(frozen=True)
class Robot:
    """What a controller drives: plant, actuators, sensors and estimator, as kernels.

    Attributes
    ----------
    name : str
        ``"ideal"`` or the realism setting that built it.
    kind : str
        The input the controller gives: ``"torque"`` (eq. 1) or ``"velocity"`` (eq. 18).
    deriv : kernel ``deriv(pp, hp, s, u, ds)``
        Continuous dynamics of the full state ``s`` (first 8 components:
        :data:`gyrover.model.STATE_NAMES`; further ones: actuator states) under the held
        command ``u``, with true parameters ``pp`` and hardware parameters ``hp``.
    on_sample : kernel ``on_sample(t, s, u, hp)``
        Applied right after the law at each control sample (e.g. the ideal rate servo).
    observe : kernel ``observe(t, k, s, hp, seed, em, sh)``
        Sensors and estimator: writes the controller's state estimate ``sh`` (8,) at
        sample ``k``; ``em`` is the estimator memory; ``seed`` the run's uint64 seed.
    disturb : kernel ``disturb(t0, t1, s, hp)``
        Instantaneous disturbances (pushes) falling in ``[t0, t1)``, applied to ``s``.
    hp : array
        Default hardware parameter vector.
    n_state, n_em : int
        Lengths of the full state and of the estimator memory.
    """

    name: str
    kind: str
    deriv: Callable
    on_sample: Callable = _hold_nothing
    observe: Callable = _observe_exact
    disturb: Callable = _no_disturbance
    hp: np.ndarray = field(default_factory=lambda: np.zeros(1))
    n_state: int = 8
    n_em: int = 1
    continuous_ok: bool = True

    def initial_state(self, s0: np.ndarray) -> np.ndarray:
        """Full state from the 8 mechanical components (actuator states start at 0)."""
        s0 = np.asarray(s0, dtype=float)
        out = np.zeros(s0.shape[:-1] + (self.n_state,))
        out[..., :8] = s0
        return out


def ideal_robot(kind: str) -> Robot:
    """Exact state, no friction, instant actuators: eq. (1) or eq. (18) as they stand."""
    if kind == "torque":
        return Robot("ideal", "torque", _ideal_torque_deriv)
    if kind == "velocity":
        return Robot("ideal", "velocity", _ideal_velocity_deriv, on_sample=_hold_rates)
    raise ValueError(f"unknown plant kind {kind!r}")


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


def _rk4(deriv, p, hp, s, u, h, k1, k2, k3, k4):
    deriv(p, hp, s, u, k1)
    deriv(p, hp, s + 0.5 * h * k1, u, k2)
    deriv(p, hp, s + 0.5 * h * k2, u, k3)
    deriv(p, hp, s + h * k3, u, k4)
    return s + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@dataclass(frozen=True)
class BatchSpec:
    """Everything a batched rollout needs, validated and laid out component-first."""

    controller: Controller
    robot: Robot
    s0: np.ndarray  #: (N, n_state)
    pp: np.ndarray  #: (N, 5)
    pc: np.ndarray  #: (N, 5)
    hp: np.ndarray  #: (N, n_hp)
    g: np.ndarray  #: (N, n_g)
    ref: np.ndarray  #: (N, n_ref)
    seed: np.ndarray  #: (N,) uint64
    n_ctrl: int
    n_sub: int
    h: float
    control_period: float
    beta_min: float
    goal_tolerance: float
    distance: Callable | None
    rec_every: int  #: 0: no trajectory
    stop_at_goal: bool = False  #: a run ends at its first sample within goal_tolerance

    @property
    def n(self) -> int:
        return self.s0.shape[0]


def _rows(x, n: int, name: str) -> np.ndarray:
    a = np.atleast_1d(np.asarray(x, dtype=float))
    if a.ndim == 1:
        a = np.broadcast_to(a, (n, a.shape[0]))
    if a.ndim != 2 or a.shape[0] != n:
        raise ValueError(f"{name} must have shape ({n}, k) or (k,), got {a.shape}")
    return np.array(a, dtype=float, order="C")  # a writable copy: one compiled signature


def make_batch_spec(
    controller: Controller,
    s0: np.ndarray,
    *,
    plant_params: np.ndarray,
    ctrl_params: np.ndarray | None = None,
    gains: np.ndarray | None = None,
    ref: np.ndarray | None = None,
    robot: Robot | None = None,
    hw_params: np.ndarray | None = None,
    seeds: np.ndarray | None = None,
    duration: float,
    control_period: float = 1e-3,
    max_step: float = 1e-3,
    beta_min: float = DEFAULT_BETA_MIN,
    distance: Callable | None = None,
    goal_tolerance: float = 0.05,
    record_period: float | None = None,
    stop_at_goal: bool = False,
) -> BatchSpec:
    """Validate and lay out the inputs of a batched rollout (see :func:`simulate_batch`)."""
    if stop_at_goal and distance is None:
        raise ValueError("stop_at_goal needs a goal distance")
    robot = robot or ideal_robot(controller.plant)
    if robot.kind != controller.plant:
        raise ValueError(f"controller {controller.name!r} drives a {controller.plant} plant, "
                         f"robot {robot.name!r} takes {robot.kind} commands")
    if not control_period > 0:
        raise ValueError("a batched rollout needs control_period > 0")
    s0 = np.atleast_2d(np.asarray(s0, dtype=float))
    n = s0.shape[0]
    if s0.shape[1] == 8 and robot.n_state != 8:
        s0 = robot.initial_state(s0)
    if s0.shape[1] != robot.n_state:
        raise ValueError(f"s0 must have shape (N, 8) or (N, {robot.n_state}), got {s0.shape}")
    pp = _rows(plant_params, n, "plant_params")
    pc = pp if ctrl_params is None else _rows(ctrl_params, n, "ctrl_params")
    if pp.shape[1] != 5 or pc.shape[1] != 5:
        raise ValueError("physical parameter rows must have 5 entries (m, R, Ix, Iz, g)")
    g = _rows(controller.gain_vector() if gains is None else gains, n, "gains")
    rf = _rows(np.zeros(1) if ref is None else ref, n, "ref")
    hp = _rows(robot.hp if hw_params is None else hw_params, n, "hw_params")
    if seeds is None:
        from ._rng import seed_for

        seeds = seed_for(0, np.arange(n))
    seeds = np.array(np.broadcast_to(np.asarray(seeds, dtype=np.uint64), (n,)), order="C")
    n_ctrl = int(round(duration / control_period))
    n_sub = max(1, math.ceil(control_period / max_step - 1e-9))
    rec = 0 if record_period is None else max(1, int(round(record_period / control_period)))
    return BatchSpec(controller, robot, np.array(s0, order="C"), pp, pc, hp, g, rf, seeds,
                     n_ctrl, n_sub, control_period / n_sub, control_period, beta_min,
                     goal_tolerance, distance, rec, bool(stop_at_goal))


def rollout_numpy(b: BatchSpec) -> BatchResult:
    """The reference engine: a Python loop over time, numpy over the batch."""
    c, rb, n = b.controller, b.robot, b.n
    T = lambda a: np.ascontiguousarray(a.T)  # noqa: E731  (component-first views)
    s, pp, pc, hp, g, rf = T(b.s0), T(b.pp), T(b.pc), T(b.hp), T(b.g), T(b.ref)
    seed = b.seed
    cs = np.zeros((c.n_memory, n))
    em = np.zeros((rb.n_em, n))
    sh = np.zeros((8, n))
    u = np.zeros((2, n))
    k1, k2, k3, k4 = (np.empty_like(s) for _ in range(4))
    alive = np.ones(n, dtype=bool)
    active = alive.copy()  # alive and, with stop_at_goal, not yet at the goal
    t_fall = np.full(n, np.nan)
    max_lean = np.zeros(n)
    dmin = np.full(n, np.nan)
    t_goal = np.full(n, np.nan)
    rows: list[np.ndarray] = []
    times: list[float] = []

    def monitor(t: float) -> None:
        # finished runs keep a state already monitored: monitoring it again changes nothing
        np.maximum(max_lean, np.abs(s[3] - 0.5 * np.pi), out=max_lean)
        if b.distance is not None:
            d = b.distance(s, rf)
            np.fmin(dmin, d, out=dmin)
            t_goal[np.isnan(t_goal) & (d <= b.goal_tolerance)] = t

    def record(t: float) -> None:
        times.append(t)
        rows.append(np.concatenate([np.full((1, n), t), s[:8], u]).T.copy())

    with np.errstate(all="ignore"):
        for k in range(b.n_ctrl):
            t = k * b.control_period
            em_new, s_tmp, u_new = em.copy(), s.copy(), u.copy()
            rb.observe(t, k, s, hp, seed, em_new, sh)
            if k == 0:
                c.init(sh, pc, g, rf, cs)
            cs_new = cs.copy()
            c.law(t, sh, pc, g, rf, cs_new, u_new)
            rb.on_sample(t, s_tmp, u_new, hp)
            for a, a_new in ((em, em_new), (cs, cs_new), (u, u_new), (s, s_tmp)):
                a[:, active] = a_new[:, active]
            monitor(t)
            if b.stop_at_goal:
                active &= np.isnan(t_goal)
                if not active.any():  # every run has ended: this sample is the last row
                    t_end = t
                    break
            if b.rec_every and k % b.rec_every == 0:
                record(t)
            s_new = s
            for _ in range(b.n_sub):
                s_new = _rk4(rb.deriv, pp, hp, s_new, u, b.h, k1, k2, k3, k4)
            rb.disturb(t, t + b.control_period, s_new, hp)
            ok = (s_new[3] > b.beta_min) & (s_new[3] < np.pi - b.beta_min)
            ok &= np.all(np.isfinite(s_new), axis=0)
            fallen = active & ~ok
            s[:, active & ok] = s_new[:, active & ok]
            t_fall[fallen] = t + b.control_period
            alive &= ~fallen
            active &= ok
            if not active.any():
                t_end = t + b.control_period
                break
        else:
            t_end = b.n_ctrl * b.control_period
        monitor(t_end)
        if b.rec_every:
            record(t_end)
    traj = np.stack(rows) if rows else None
    return BatchResult(
        final_state=s.T.copy(), fell=~alive, t_fall=t_fall, max_abs_lean_error=max_lean,
        min_distance=dmin, time_to_goal=t_goal, final_input=u.T.copy(), trajectory=traj,
        t=np.array(times) if rows else None,
    )


def simulate_batch(controller: Controller, s0: np.ndarray, *, engine: str = "numpy",
                   **kwargs) -> BatchResult:
    """Run N sampled closed loops at once.

    Parameters
    ----------
    controller : Controller
        The law; its ``plant`` selects eq. (1) or eq. (18).
    s0 : array, shape (N, 8)
        Initial states (:data:`gyrover.model.STATE_NAMES`).
    engine : {"numpy", "numba"}
        ``"numpy"``: the reference loop (vectorised over the batch);
        ``"numba"``: the compiled parallel engine of :mod:`gyrover.batch`. Both execute
        the same kernels.
    **kwargs
        See :func:`make_batch_spec`: ``plant_params`` and ``ctrl_params`` (N, 5) or (5,),
        ``gains``, ``ref``, ``robot``, ``hw_params``, ``seeds``, ``duration``,
        ``control_period``, ``max_step``, ``beta_min``, ``distance`` (kernel
        ``distance(s, ref)``, monitored every sample), ``goal_tolerance``,
        ``record_period`` (record the trajectory; None: summaries only).
    """
    spec = make_batch_spec(controller, s0, **kwargs)
    if engine == "numpy":
        return rollout_numpy(spec)
    if engine == "numba":
        from .batch import rollout_numba

        return rollout_numba(spec)
    raise ValueError(f"unknown engine {engine!r} (numpy or numba)")


def simulate(
    controller: Controller,
    s0: np.ndarray,
    *,
    plant_params: Params,
    ctrl_params: Params | None = None,
    gains=None,
    ref: np.ndarray | None = None,
    robot: Robot | None = None,
    hw_params: np.ndarray | None = None,
    seed: int = 0,
    duration: float = 15.0,
    control_period: float = 1e-3,
    max_step: float = 1e-3,
    beta_min: float = DEFAULT_BETA_MIN,
    record_period: float = 0.01,
    rtol: float = 1e-11,
    atol: float = 1e-12,
    distance: Callable | None = None,
    goal_tolerance: float = 0.05,
    engine: str = "numba",
) -> Result:
    """Simulate one closed loop and return its trajectory.

    ``control_period = 0`` evaluates the law continuously inside ``solve_ivp``
    (DOP853 at ``rtol``/``atol``; ideal robot only); otherwise the law is sampled with
    zero-order hold and the plant integrated with RK4 by the batched engine with N = 1
    (``engine="numba"``, compiled, or ``"numpy"``, the reference loop).

    ``meta`` of the result holds ``max_abs_lean_error`` and, with a ``distance`` kernel,
    ``time_to_goal`` (first control sample, or trajectory row when continuous, within
    ``goal_tolerance``; None if never).
    """
    from ._rng import seed_for

    s0 = np.asarray(s0, dtype=float).reshape(-1)
    ctrl_params = ctrl_params or plant_params
    gvec = controller.gain_vector(gains)
    rvec = np.zeros(1) if ref is None else np.atleast_1d(np.asarray(ref, dtype=float))
    pp, pc = plant_params.as_array(), ctrl_params.as_array()
    robot = robot or ideal_robot(controller.plant)
    meta = {"control_period": control_period, "plant": controller.plant, "robot": robot.name}
    if control_period > 0:
        b = simulate_batch(
            controller, s0[None], engine=engine, plant_params=pp, ctrl_params=pc, gains=gvec,
            ref=rvec, robot=robot, hw_params=hw_params, seeds=seed_for(seed, 0)[None],
            duration=duration, control_period=control_period, max_step=max_step,
            beta_min=beta_min, record_period=record_period, distance=distance,
            goal_tolerance=goal_tolerance,
        )
        traj = b.trajectory[:, 0, :]
        fell = bool(b.fell[0])
        tg = float(b.time_to_goal[0])
        meta.update(max_abs_lean_error=float(b.max_abs_lean_error[0]),
                    time_to_goal=None if math.isnan(tg) else tg, final_full_state=b.final_state[0])
        return Result(traj[:, 0], traj, COLUMNS, fell, float(b.t_fall[0]) if fell else None, meta)
    if controller.extra.get("stateful", False):
        raise ValueError(f"controller {controller.name!r} keeps memory; use control_period > 0")
    if robot.name != "ideal":
        raise ValueError("continuous control (control_period = 0) needs the ideal robot")
    res = _simulate_continuous(
        controller, s0[:8], pp, pc, gvec, rvec, duration, beta_min, record_period, rtol, atol,
        meta,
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
    deriv = torque_deriv_k if controller.plant == "torque" else velocity_deriv_k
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
