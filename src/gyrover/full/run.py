"""``gyrover run TASK --robot full``: run a scenario on the full robot and summarise it.

Scenarios are resolved by the one loader, :func:`gyrover.scenario.load_scenario` with
``robot = "full"`` (its keys: the disk's initial state plus ``theta0``, ``theta_dot0``,
``beta_a_dot0``; the simulation settings, ``max_step`` defaulting to 2.5e-4 s; every
field of :class:`gyrover.full.params.FullParams` in place of the disk's ``m R Ix Iz g``;
the controller's gains; the task's keys; ``h_comp`` and ``inner_loop``, see
docs/scenarios.md). :func:`load_full_scenario` is that call.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._rng import seed_for
from ..control import Controller
from ..engine.spec import BatchResult
from ..model import SB, SG
from ..robot import Robot
from ..scenario import (
    FULL_EXTRA_KEYS,
    FULL_MAX_STEP,
    FULL_STATE_KEYS,
    INNER_LOOPS,
    Scenario,
    load_scenario,
)
from ..tasks.base import GOAL_TOLERANCE
from .robot import N_STATE, O_NORMAL, O_USE, STATE_NAMES, build_full_robot

__all__ = ["load_full_scenario", "run_full", "FULL_STATE_KEYS", "EXTRA_KEYS", "FULL_MAX_STEP",
           "INNER_LOOPS", "simulate_scenario", "summarise_full", "write_full_outputs",
           "FullResult", "full_result", "simulate_full", "COLUMNS", "STATUS"]

EXTRA_KEYS = FULL_EXTRA_KEYS


def load_full_scenario(task: str, controller: str = "paper", *, file: str | Path | None = None,
                       overrides: dict | None = None) -> Scenario:
    """``load_scenario(..., robot="full")``; raises :class:`~gyrover.scenario.ScenarioError`
    on bad input."""
    return load_scenario(task, controller, file=file, overrides=overrides, robot="full")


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
    goal_tolerance: float = GOAL_TOLERANCE,
    engine: str = "numba",
    seeds: np.ndarray | None = None,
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
    seeds : array (N,) of uint64, optional
        Per-run seeds of the sensor noise (default zeros; used only with realism).
    """
    from ..engine import simulate_batch

    s0 = np.atleast_2d(np.asarray(s0, dtype=float))
    if s0.shape[1] != N_STATE:
        raise ValueError(f"s0 must have shape (N, {N_STATE}), got {s0.shape}")
    if not (duration > 0 and control_period > 0 and max_step > 0):
        raise ValueError("duration, control_period and max_step must be > 0")
    b = simulate_batch(controller, s0, engine=engine, plant_params=ctrl_params,
                       ctrl_params=ctrl_params, gains=gains, ref=ref, robot=robot,
                       hw_params=hw_params,
                       seeds=(np.zeros(s0.shape[0], dtype=np.uint64) if seeds is None
                              else np.asarray(seeds, dtype=np.uint64)),
                       duration=duration, control_period=control_period,
                       max_step=max_step, beta_min=beta_min, distance=distance,
                       goal_tolerance=goal_tolerance, record_period=record_period)
    return full_result(b, {"control_period": control_period, "robot": robot.name})

def simulate_scenario(sc: Scenario, engine: str = "numba", *, s0: np.ndarray | None = None,
                      seeds: np.ndarray | None = None,
                      duration: float | None = None) -> FullResult:
    """Run a resolved full-robot scenario in the engine (``engine``: ``numba``, the
    compiled per-run driver, or ``numpy``, the reference: the same bits).

    ``s0`` (N, n_state) and ``seeds`` (N,) run N starts of the same robot (default: the
    scenario's start and seed); ``duration`` overrides the scenario's."""
    f = _setup(sc)
    rb = build_full_robot(f.params, f.onboard, kind=sc.controller.plant, h_comp=f.h_comp,
                          K=f.K, gamma_ref=float(sc.s0[SG]), period=sc.sim.control_period,
                          schedule=f.schedule, realism=f.realism, sensors=f.sensors)
    s = sc.sim
    return simulate_full(
        sc.controller, rb, sc.s0 if s0 is None else s0, ctrl_params=sc.params.as_array(),
        gains=sc.controller.gain_vector(sc.gains), ref=sc.ref,
        duration=s.duration if duration is None else duration,
        control_period=s.control_period, max_step=s.max_step, beta_min=s.beta_min,
        record_period=s.record_period, distance=sc.task.distance,
        goal_tolerance=float(sc.values.get("goal_tolerance") or GOAL_TOLERANCE), engine=engine,
        seeds=seed_for(s.seed, 0)[None] if seeds is None else seeds,
    )


def _f(x) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def _setup(sc: Scenario):
    if sc.full is None:
        raise ValueError("not a full-robot scenario (load it with robot='full')")
    return sc.full


def summarise_full(sc: Scenario, r: FullResult) -> dict:
    """Summary of run 0 (every figure from its trajectory or its final state)."""
    fs = r.final_state[0]
    names = COLUMNS[1:15]
    t = r.column("t")
    beta = r.column("beta")
    x, y = r.column("x"), r.column("y")
    out: dict = {
        "task": sc.task.name, "controller": sc.controller.name, "robot": "full",
        "onboard": sc.full.onboard, "h_comp": sc.full.h_comp,
        "realism": sc.values.get("realism", "ideal"), "seed": sc.sim.seed,
        "fell": bool(r.status[0] != 0), "end_reason": r.reason[0],
        "t_end": float(r.t_end[0]), "duration": sc.sim.duration,
        "control_period": sc.sim.control_period, "max_step": sc.sim.max_step,
        "final_state": {n: _f(fs[i]) for i, n in enumerate(names)},
        "final_lean_error": _f(fs[SB] - math.pi / 2),
        "max_abs_lean_error": _f(r.max_abs_lean_error[0]),
        "min_normal_force": _f(r.min_normal_force[0]),
        "max_friction_use": _f(r.max_friction_use[0]), "mu": sc.full.params.mu,
        "flywheel_momentum": sc.full.params.h,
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
    scenario: Scenario
    result: FullResult
    summary: dict


def run_full(sc: Scenario, engine: str = "numba") -> FullRunOutput:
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


