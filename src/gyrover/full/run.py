"""``gyrover run TASK --robot full``: resolve a scenario for the full robot, run it,
summarise it.

Keys: the disk's initial state (``x0 .. gamma_dot0``) plus ``theta0``,
``theta_dot0``, ``beta_a_dot0`` (``beta_a0`` is a robot key); the simulation settings
(``max_step`` defaults to 2.5e-4 s here: the gimbal's nutation is fast); every field of
:class:`gyrover.full.params.FullParams`; the controller's gains; the task's keys;
``h_comp`` (1: the disk laws see ``gamma_dot + h / (Iz + m R^2)``); ``inner_loop``
(``track``: the gain-scheduled balance-and-steer loop; ``direct``: u1 by the tilt's
gyroscopic reaction, u2 or the rate loops by the drive). The disk model's
``m, Ix, Iz`` are not keys of the full robot (its masses and inertias are per body).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ValidationError

from ..control import Controller, get_controller
from ..engine.spec import BatchResult
from ..robot import Robot
from ..scenario import (
    STATE_KEYS,
    ScenarioError,
    SimSettings,
    _number,
    _validation_message,
    read_toml,
)
from ..tasks import TaskSpec, get_task
from .params import FullParams
from .robot import (
    N_STATE,
    O_NORMAL,
    O_USE,
    S_BAD,
    S_TH,
    S_THD,
    STATE_NAMES,
    build_full_robot,
    initial_state,
)

__all__ = ["FullScenario", "load_full_scenario", "run_full", "FULL_STATE_KEYS", "EXTRA_KEYS",
           "FULL_MAX_STEP", "FullResult", "simulate_full", "COLUMNS", "STATUS"]

FULL_STATE_KEYS: tuple[str, ...] = ("theta0", "theta_dot0", "beta_a_dot0")
EXTRA_KEYS: dict = {"h_comp": 0.0, "inner_loop": "track"}
FULL_MAX_STEP = 2.5e-4


@dataclass(frozen=True)
class FullScenario:
    task: TaskSpec
    controller: Controller
    params: FullParams
    gains: BaseModel
    sim: SimSettings
    s0: np.ndarray  #: (16,)
    ref: np.ndarray
    onboard: str
    h_comp: bool
    K: np.ndarray | None
    values: dict = field(default_factory=dict)
    schedule: np.ndarray | None = None


def load_full_scenario(task: str, controller: str = "paper", *, file: str | Path | None = None,
                       overrides: dict | None = None) -> FullScenario:
    """Resolve a full-robot scenario; raises :class:`ScenarioError` on bad input."""
    try:
        tspec = get_task(task)
        ctrl = get_controller(task, controller)
    except (ValueError, KeyError) as e:
        raise ScenarioError(str(e).strip("'\"")) from None
    raw: dict = {}
    if file is not None:
        raw.update(read_toml(file))
    raw.update(overrides or {})
    fkeys = tuple(FullParams.model_fields)
    gain_keys = tuple(ctrl.gains.model_fields)
    known = (set(STATE_KEYS) | set(FULL_STATE_KEYS) | set(SimSettings.model_fields) | set(fkeys)
             | set(gain_keys) | set(tspec.keys) | set(EXTRA_KEYS) | {"realism"})
    unknown = sorted(set(raw) - known)
    if unknown:
        hint = " (the full robot has per-body masses and inertias)" \
            if unknown[0] in ("m", "Ix", "Iz") else ""
        raise ScenarioError(f"unknown key {unknown[0]!r} for --robot full{hint} "
                            f"(known keys: {', '.join(sorted(known))})")
    if str(raw.get("realism", "ideal")).strip() != "ideal":
        raise ScenarioError("realism: the full robot is simulated with ideal sensors only "
                            "(realism = ideal)")
    fvals = {}
    for k in fkeys:
        if k not in raw:
            continue
        v = raw[k]
        if k == "tilt_locked":
            if isinstance(v, str) and v.strip().lower() in ("true", "1", "yes"):
                v = True
            elif isinstance(v, str) and v.strip().lower() in ("false", "0", "no"):
                v = False
            elif isinstance(v, int | float) and not isinstance(v, bool) and v in (0, 1):
                v = bool(v)
            if not isinstance(v, bool):
                raise ScenarioError(f"tilt_locked: expected true or false, got {v!r}")
            fvals[k] = v
        else:
            fvals[k] = _number(k, v)
    try:
        fp = FullParams(**fvals)
    except ValidationError as e:
        raise ScenarioError(_validation_message(e)) from None
    svals: dict = {"duration": tspec.duration, "max_step": FULL_MAX_STEP}
    for k in SimSettings.model_fields:
        if k in raw:
            x = _number(k, raw[k])
            if k == "seed":
                if x != int(x):
                    raise ScenarioError(f"seed: expected an integer, got {raw[k]!r}")
                x = int(x)
            svals[k] = x
    try:
        sim = SimSettings(**svals)
    except ValidationError as e:
        raise ScenarioError(_validation_message(e)) from None
    if sim.control_period == 0:
        raise ScenarioError("control_period = 0 (continuous control) is not available for "
                            "the full robot")
    try:
        gains = ctrl.gains(**{k: _number(k, raw[k]) for k in gain_keys if k in raw})
    except ValidationError as e:
        raise ScenarioError(_validation_message(e)) from None
    tvals = {}
    for k, default in tspec.keys.items():
        v = raw.get(k, default)
        tvals[k] = v if isinstance(default, str) or (default is None and isinstance(v, str)) \
            else (None if v is None else _number(k, v))
    h_comp = _number("h_comp", raw.get("h_comp", 0.0))
    if h_comp not in (0.0, 1.0):
        raise ScenarioError(f"h_comp: expected 0 or 1, got {raw.get('h_comp')!r}")
    st = {k: raw.get(k, tspec.start.get(k, 0.0)) for k in (*STATE_KEYS, *FULL_STATE_KEYS)}
    st = {k: None if v is None else _number(k, v) for k, v in st.items()}
    if not sim.beta_min < st["beta0"] < math.pi - sim.beta_min:
        raise ScenarioError(f"beta0 = {st['beta0']!r} must lie in (beta_min, pi - beta_min)")
    if abs(st["theta0"]) >= math.pi:
        raise ScenarioError(f"theta0 = {st['theta0']!r} must lie in (-pi, pi)")
    dp = fp.disk_params()
    if st["gamma_dot0"] is None:
        if task == "balance":
            from ..control.balance import steady_turn_gamma_dot

            try:
                st["gamma_dot0"] = steady_turn_gamma_dot(dp, st["beta0"], st["alpha_dot0"])
            except ValueError as e:
                raise ScenarioError(f"gamma_dot0 not given and {e}") from None
        else:
            st["gamma_dot0"] = 0.0
    try:
        ref = np.asarray(tspec.make_ref(tvals), dtype=float)
    except ValueError as e:
        raise ScenarioError(str(e)) from None
    s0 = initial_state(fp, np.array([st[k] for k in STATE_KEYS]))
    s0[S_TH], s0[S_THD], s0[S_BAD] = st["theta0"], st["theta_dot0"], st["beta_a_dot0"]
    inner = str(raw.get("inner_loop", "track")).strip()
    if inner not in ("track", "direct"):
        raise ScenarioError(f"inner_loop: expected track or direct, got {inner!r}")
    K = schedule = None
    if controller in ("lqr", "nonlinear"):
        from .control import lqr_gain

        try:
            K = lqr_gain(fp, gains)
        except ValueError as e:
            raise ScenarioError(str(e)) from None
        onboard = controller
    elif controller == "none":
        onboard = "none"
    elif inner == "direct":
        onboard = ctrl.plant  # torque (eq. 1) or velocity (eq. 18) commands, tilt realised
    else:
        from .control import tracking_schedule

        if fp.tilt_locked:
            raise ScenarioError("inner_loop = track steers by the flywheel tilt: tilt_locked "
                                "must be false")
        schedule = tracking_schedule(fp)
        onboard = "track-torque" if ctrl.plant == "torque" else "track"
    values = {**st, **sim.model_dump(), **fp.model_dump(), **gains.model_dump(), **tvals,
              "h_comp": h_comp, "inner_loop": inner, "realism": "ideal"}
    return FullScenario(tspec, ctrl, fp, gains, sim, s0, ref, onboard, bool(h_comp), K, values,
                        schedule)


#: Why a run ended (index = status code): the engine's reasons
#: (:data:`gyrover.engine.spec.REASONS`, ``duration`` read as ``running``) and the full
#: robot's (:data:`gyrover.full.robot.END_REASONS`).
STATUS: tuple[str, ...] = ("running", "fell", "lift-off", "slip", "tilt range", "tilt rate",
                           "not finite", "goal")
_STATUS_OF = {"duration": "running", "non_finite": "not finite"}
#: Trajectory columns of the full robot (the engine's columns, reordered).
COLUMNS: tuple[str, ...] = ("t", *STATE_NAMES[:14], "normal_force", "friction_use",
                            "tau_d", "tau_t", "tau_s", "u1", "u2")


@dataclass
class FullResult:
    """Runs of the full robot: a view of the engine's
    :class:`~gyrover.engine.spec.BatchResult` (arrays over runs; trajectory (T, N,
    len(COLUMNS)))."""

    final_state: np.ndarray
    status: np.ndarray  #: codes of :data:`STATUS`
    t_end: np.ndarray
    min_normal_force: np.ndarray  #: over every control sample and the final state
    max_friction_use: np.ndarray  #: likewise
    min_distance: np.ndarray
    time_to_goal: np.ndarray
    max_abs_lean_error: np.ndarray
    trajectory: np.ndarray | None = None
    n_rows: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    @property
    def reason(self) -> list[str]:
        """Why each run ended (``"running"``: it lasted the whole duration)."""
        return [STATUS[int(c)] for c in self.status]

    @property
    def ended_early(self) -> np.ndarray:
        return self.status != 0

    def column(self, name: str, run: int = 0) -> np.ndarray:
        """One trajectory column of one run (its recorded rows only)."""
        if self.trajectory is None:
            raise ValueError("no trajectory recorded (record_period=None)")
        try:
            c = COLUMNS.index(name)
        except ValueError:
            raise KeyError(f"no column {name!r}; columns are {', '.join(COLUMNS)}") from None
        return self.trajectory[: self.n_rows[run], run, c]

    def to_csv(self, path, run: int = 0) -> None:
        """Write one run's trajectory with a header row, at full precision."""
        rows = self.trajectory[: self.n_rows[run], run, :]
        np.savetxt(path, rows, delimiter=",", header=",".join(COLUMNS), comments="",
                   fmt="%.17g")


def full_result(b: BatchResult, meta: dict | None = None) -> FullResult:
    """The :class:`FullResult` view of an engine result ``b`` of the full robot."""
    status = np.array([STATUS.index(_STATUS_OF.get(r, r)) for r in b.reason], dtype=np.int64)
    traj = None
    if b.trajectory is not None:
        traj = b.trajectory[:, :, [b.columns.index(c) for c in COLUMNS]]
    return FullResult(b.final_state, status, b.t_end, b.output_min[:, O_NORMAL],
                      b.output_max[:, O_USE], b.min_distance, b.time_to_goal,
                      b.max_abs_lean_error, traj, b.n_rows, dict(meta or {}))


def simulate_full(
    controller: Controller,
    robot: Robot,
    s0: np.ndarray,
    *,
    ctrl_params: np.ndarray,
    gains: np.ndarray | None = None,
    ref: np.ndarray | None = None,
    hw_params: np.ndarray | None = None,
    duration: float,
    control_period: float = 1e-3,
    max_step: float = FULL_MAX_STEP,
    beta_min: float = 0.3,
    record_period: float | None = 0.01,
    distance: Callable | None = None,
    goal_tolerance: float = 0.05,
    engine: str = "numba",
) -> FullResult:
    """Run N closed loops of the full robot in the engine
    (:func:`gyrover.engine.simulate_batch`).

    Parameters
    ----------
    controller : Controller
        Outer law on the disk's 8 states; its commands go to the robot's on-board loop.
    robot : Robot
        From :func:`gyrover.full.robot.build_full_robot`.
    s0 : array (N, n_state) or (n_state,)
        Initial full states (:data:`gyrover.full.robot.STATE_NAMES`).
    ctrl_params : array (N, 5) or (5,)
        The disk parameters the outer law uses (``FullParams.disk_params()``); the
        plant's own parameters are in the hardware vector.
    hw_params : array (N, n_hp) or (n_hp,)
        Per-run hardware vectors (default ``robot.hp``).
    engine : {"numba", "numpy"}
        The compiled per-run driver or the numpy reference (the same bits).
    """
    from ..engine import simulate_batch

    s0 = np.atleast_2d(np.asarray(s0, dtype=float))
    if s0.shape[1] != N_STATE:
        raise ValueError(f"s0 must have shape (N, {N_STATE}), got {s0.shape}")
    if not (duration > 0 and control_period > 0 and max_step > 0):
        raise ValueError("duration, control_period and max_step must be > 0")
    b = simulate_batch(controller, s0, engine=engine, plant_params=ctrl_params,
                       ctrl_params=ctrl_params, gains=gains, ref=ref, robot=robot,
                       hw_params=hw_params, seeds=np.zeros(s0.shape[0], dtype=np.uint64),
                       duration=duration, control_period=control_period,
                       max_step=max_step, beta_min=beta_min, distance=distance,
                       goal_tolerance=goal_tolerance, record_period=record_period)
    return full_result(b, {"control_period": control_period, "robot": robot.name})

def simulate_scenario(sc: FullScenario, engine: str = "numba") -> FullResult:
    """Run a resolved full-robot scenario in the engine (``engine``: ``numba``, the
    compiled per-run driver, or ``numpy``, the reference: the same bits)."""
    rb = build_full_robot(sc.params, sc.onboard, kind=sc.controller.plant, h_comp=sc.h_comp,
                          K=sc.K, gamma_ref=float(sc.s0[4]), period=sc.sim.control_period,
                          schedule=sc.schedule)
    s = sc.sim
    return simulate_full(
        sc.controller, rb, sc.s0, ctrl_params=sc.params.disk_params().as_array(),
        gains=sc.controller.gain_vector(sc.gains), ref=sc.ref, duration=s.duration,
        control_period=s.control_period, max_step=s.max_step, beta_min=s.beta_min,
        record_period=s.record_period, distance=sc.task.distance,
        goal_tolerance=float(sc.values.get("goal_tolerance") or 0.05), engine=engine,
    )


def _f(x) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def summarise_full(sc: FullScenario, r: FullResult) -> dict:
    """Summary of run 0 (every figure from its trajectory or its final state)."""
    fs = r.final_state[0]
    names = COLUMNS[1:15]
    t = r.column("t")
    beta = r.column("beta")
    x, y = r.column("x"), r.column("y")
    out: dict = {
        "task": sc.task.name, "controller": sc.controller.name, "robot": "full",
        "onboard": sc.onboard, "h_comp": sc.h_comp,
        "fell": bool(r.status[0] != 0), "end_reason": r.reason[0],
        "t_end": float(r.t_end[0]), "duration": sc.sim.duration,
        "control_period": sc.sim.control_period, "max_step": sc.sim.max_step,
        "final_state": {n: _f(fs[i]) for i, n in enumerate(names)},
        "final_lean_error": _f(fs[3] - math.pi / 2),
        "max_abs_lean_error": _f(r.max_abs_lean_error[0]),
        "min_normal_force": _f(r.min_normal_force[0]),
        "max_friction_use": _f(r.max_friction_use[0]), "mu": sc.params.mu,
        "flywheel_momentum": sc.params.h,
        "max_abs_tilt": _f(np.max(np.abs(r.column("beta_a")))),
        "max_abs_tilt_rate": _f(np.max(np.abs(r.column("beta_a_dot")))),
        "max_abs_tau_t": _f(np.max(np.abs(r.column("tau_t")))),
        "max_abs_tau_d": _f(np.max(np.abs(r.column("tau_d")))),
    }
    last = t >= t[-1] - 10.0
    out["lean_error_last_10s"] = _f(np.max(np.abs(beta[last] - math.pi / 2)))
    out["max_contact_drift"] = _f(np.max(np.hypot(x - x[0], y - y[0])))
    if sc.task.name == "stand":
        out["settled"] = bool(r.status[0] == 0 and out["lean_error_last_10s"] < 0.01
                              and out["max_contact_drift"] < 0.5)
    if sc.task.distance is not None:
        s8 = fs[:8]
        out["final_distance_to_goal"] = _f(sc.task.distance(s8, sc.ref))
        out["goal_tolerance"] = sc.values.get("goal_tolerance")
        out["time_to_goal"] = _f(r.time_to_goal[0])
    if sc.task.summary is not None:
        out.update(sc.task.summary(fs[:8], sc.ref))
    return out


@dataclass
class FullRunOutput:
    scenario: FullScenario
    result: FullResult
    summary: dict


def run_full(sc: FullScenario, engine: str = "numba") -> FullRunOutput:
    """Simulate (``engine``: see :func:`simulate_scenario`) and summarise."""
    r = simulate_scenario(sc, engine)
    return FullRunOutput(sc, r, summarise_full(sc, r))


def write_full_outputs(out: FullRunOutput, directory: str | Path) -> None:
    """``trajectory.csv`` (columns :data:`COLUMNS`) and ``summary.json``."""
    import json

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    out.result.to_csv(d / "trajectory.csv")
    (d / "summary.json").write_text(json.dumps(out.summary, indent=2, allow_nan=False) + "\n")


