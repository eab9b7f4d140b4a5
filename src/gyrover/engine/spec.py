"""The engine's inputs and outputs: :class:`BatchSpec` (validated, laid out
component-first), :class:`BatchResult` (per-run outcomes) and :class:`Result` (one run's
trajectory with named columns).

How a run ends (``reason``, :data:`REASONS`): ``"duration"`` (it ran to the end),
``"fell"`` (beta left ``(beta_min, pi - beta_min)``), ``"non_finite"`` (a state
component overflowed or became NaN: not a fall, a numerical failure, reported apart) or
``"goal"`` (with ``stop_at_goal``, its first sample within the goal tolerance), or one
of the robot's own :attr:`gyrover.robot.Robot.end_reasons` (code ``R_ROBOT + k`` for its
``k``-th, 1-based: the full robot's lift-off, slip, tilt range, tilt rate).

A robot's :attr:`~gyrover.robot.Robot.output_names` are further trajectory columns, after
:data:`COLUMNS` (:func:`columns_of`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .._rng import seed_for
from ..control.base import Controller
from ..model import STATE_NAMES
from ..robot import Robot, ideal_robot

__all__ = [
    "COLUMNS", "DEFAULT_BETA_MIN", "REASONS", "R_DURATION", "R_FELL", "R_NON_FINITE",
    "R_GOAL", "R_ROBOT", "Result", "BatchResult", "BatchSpec", "make_batch_spec",
    "reason_names", "batch_result", "columns_of", "reasons_of",
]

#: Columns of a trajectory (x, y: the contact point A; u1, u2: the applied plant input).
COLUMNS: tuple[str, ...] = ("t", *STATE_NAMES, "u1", "u2")
#: Default fall threshold: the shell touches the ground at about this lean from the floor.
DEFAULT_BETA_MIN = 0.3
#: How a run ends, by code (the compiled loop keeps the integer code).
REASONS: tuple[str, ...] = ("duration", "fell", "non_finite", "goal")
R_DURATION, R_FELL, R_NON_FINITE, R_GOAL = range(4)
#: A robot's k-th end reason (1-based) has code R_ROBOT + k.
R_ROBOT = len(REASONS) - 1


def columns_of(robot: Robot) -> tuple[str, ...]:
    """Trajectory columns of a run of ``robot``: :data:`COLUMNS`, then its outputs."""
    return COLUMNS + tuple(robot.output_names)


def reasons_of(robot: Robot) -> tuple[str, ...]:
    """End reasons of a run of ``robot`` by code: :data:`REASONS`, then its own."""
    return REASONS + tuple(robot.end_reasons)


def reason_names(codes: np.ndarray, reasons: tuple[str, ...] = REASONS) -> np.ndarray:
    """Reason strings (``reasons``, default :data:`REASONS`) of integer codes."""
    return np.asarray(reasons)[np.asarray(codes, dtype=np.int64)]


@dataclass
class Result:
    """One simulated run: a trajectory with named columns and what happened."""

    t: np.ndarray
    data: np.ndarray  #: shape (T, len(columns)); column 0 is t
    columns: tuple[str, ...]
    fell: bool
    t_fall: float | None
    meta: dict = field(default_factory=dict)
    reason: str = "duration"  #: how the run ended, one of :data:`REASONS`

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
    """Per-run outcomes of a batched rollout (arrays of length N)."""

    final_state: np.ndarray  #: (N, n_state): the last finite state
    fell: np.ndarray  #: (N,) bool: reason == "fell"
    t_fall: np.ndarray  #: (N,) nan where the run did not fall
    max_abs_lean_error: np.ndarray  #: (N,)
    min_distance: np.ndarray  #: (N,) smallest goal distance seen (nan without a goal)
    time_to_goal: np.ndarray  #: (N,) first sample time within tolerance (nan if never)
    final_input: np.ndarray  #: (N, 2)
    reason: np.ndarray  #: (N,) str: how each run ended, one of :data:`REASONS`
    t_end: np.ndarray  #: (N,) time each run ended [s]
    trajectory: np.ndarray | None = None  #: (T, N, len(columns)) when recorded
    t: np.ndarray | None = None
    columns: tuple[str, ...] = COLUMNS  #: of the trajectory (:func:`columns_of`)
    n_rows: np.ndarray | None = None  #: (N,) rows of each run in the trajectory
    #: (N, n_out): smallest and largest value of each robot output over the run
    output_min: np.ndarray | None = None
    output_max: np.ndarray | None = None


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
    goal_tolerance: float = 0.05,  # = gyrover.tasks.GOAL_TOLERANCE (test_engine_imports)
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
    clash = (set(robot.output_names) & set(COLUMNS)) | (set(robot.end_reasons) & set(REASONS))
    if clash:
        raise ValueError(f"robot {robot.name!r} redefines the engine's {sorted(clash)}")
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
        seeds = seed_for(0, np.arange(n))
    seeds = np.array(np.broadcast_to(np.asarray(seeds, dtype=np.uint64), (n,)), order="C")
    n_ctrl = int(round(duration / control_period))
    n_sub = max(1, math.ceil(control_period / max_step - 1e-9))
    rec = 0 if record_period is None else max(1, int(round(record_period / control_period)))
    return BatchSpec(controller, robot, np.array(s0, order="C"), pp, pc, hp, g, rf, seeds,
                     n_ctrl, n_sub, control_period / n_sub, control_period, beta_min,
                     goal_tolerance, distance, rec, bool(stop_at_goal))


def batch_result(final: np.ndarray, reason: np.ndarray, t_end: np.ndarray,
                 maxlean: np.ndarray, dmin: np.ndarray, tgoal: np.ndarray, u: np.ndarray,
                 traj: np.ndarray | None, nrec: np.ndarray, robot: Robot,
                 omin: np.ndarray, omax: np.ndarray) -> BatchResult:
    """A :class:`BatchResult` from a driver's per-run outputs (run-first arrays; integer
    reason codes; ``traj`` (rows, N, len(columns_of(robot))) with ``nrec`` rows written
    per run, or None; ``omin``/``omax`` (N, >= n_out) the outputs' extremes)."""
    t = None
    if traj is not None and nrec.size == 0:  # no runs: no rows
        traj, t = traj[:0, :0], np.zeros(0)
    elif traj is not None:
        traj = traj[:int(nrec.max())]
        t = traj[:, int(np.argmax(nrec)), 0].copy()  # the longest run (runs end early)
    reason = np.asarray(reason, dtype=np.int64)
    fell = reason == R_FELL
    n_out = len(robot.output_names)
    return BatchResult(final, fell, np.where(fell, t_end, np.nan), maxlean, dmin, tgoal, u,
                       reason_names(reason, reasons_of(robot)),
                       np.asarray(t_end, dtype=float), traj, t, columns_of(robot),
                       None if traj is None else np.asarray(nrec, dtype=np.int64),
                       omin[:, :n_out] if n_out else None,
                       omax[:, :n_out] if n_out else None)
