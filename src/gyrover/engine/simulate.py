"""Front doors of the engine: :func:`simulate_batch` (N sampled closed loops) and
:func:`simulate` (one run, sampled or continuous)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .._rng import seed_for
from ..control.base import Controller
from ..params import Params
from ..robot import Robot, ideal_robot
from .compiled import rollout_compiled
from .continuous import simulate_continuous
from .numpy_driver import rollout_numpy
from .spec import DEFAULT_BETA_MIN, BatchResult, Result, make_batch_spec

__all__ = ["simulate", "simulate_batch", "ENGINES"]

#: Engines a caller can name: the numpy reference and the compiled drivers.
ENGINES: tuple[str, ...] = ("numpy", "numba")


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
        ``"numba"``: the compiled drivers of :mod:`gyrover.engine.compiled` (per run, or
        SIMD lanes). Both run the loop of :mod:`gyrover.engine.loop`.
    **kwargs
        See :func:`make_batch_spec`: ``plant_params`` and ``ctrl_params`` (N, 5) or (5,),
        ``gains``, ``ref``, ``robot``, ``hw_params``, ``seeds``, ``duration``,
        ``control_period``, ``max_step``, ``beta_min``, ``distance`` (kernel
        ``distance(s, ref)``, monitored every sample), ``goal_tolerance``,
        ``record_period`` (record the trajectory; None: summaries only).
    """
    if engine not in ENGINES:
        raise ValueError(f"unknown engine {engine!r} (numpy or numba)")
    spec = make_batch_spec(controller, s0, **kwargs)
    return rollout_numpy(spec) if engine == "numpy" else rollout_compiled(spec)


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
    goal_tolerance: float = 0.05,  # = gyrover.tasks.GOAL_TOLERANCE (test_engine_imports)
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
        meta["t_end"] = float(b.t_end[0])
        return Result(traj[:, 0], traj, b.columns, fell, float(b.t_fall[0]) if fell else None,
                      meta, str(b.reason[0]))
    if controller.extra.get("stateful", False):
        raise ValueError(f"controller {controller.name!r} keeps memory; use control_period > 0")
    if robot.name != "ideal":
        raise ValueError("continuous control (control_period = 0) needs the ideal robot")
    res = simulate_continuous(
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
