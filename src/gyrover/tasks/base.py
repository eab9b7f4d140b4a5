"""What a task is: its reference, its errors, its start, its success criterion.

A :class:`TaskSpec` tells the engine, the scenario layer and every study how to build
the task reference vector ``ref`` (the ``ref`` argument of every control law) from
scenario keys, how far the robot is from its goal (a kernel, monitored during the run),
the default start and duration, the figures a run summary adds, and when a run
succeeds. One criterion per task, used by ``gyrover run``, ``robustness``, ``sweep``,
``roa`` and the report (each task in docs/scenarios.md states it):

* **balance**: the run did not fall nor go non-finite, and ``|beta(T) - pi/2| <
  lean_tolerance`` at its end ``T`` (0.02 rad by default);
* **tracking** (position, line, route): the run did not fall nor go non-finite, and came
  within ``goal_tolerance`` of its goal at some control sample (0.05 m by default).

The ``fell`` argument of the success functions is true for a run that fell or went
non-finite.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

__all__ = ["TaskSpec", "GOAL_TOLERANCE", "LEAN_TOLERANCE", "balance_success",
           "tracking_success"]

#: Default goal tolerance of the tracking tasks [m].
GOAL_TOLERANCE = 0.05
#: Default end-of-run lean tolerance of the balance task [rad].
LEAN_TOLERANCE = 0.02
HALF_PI = 0.5 * np.pi


def balance_success(fell, final_state, time_to_goal, values: Mapping) -> np.ndarray:
    """Not fallen and ``|beta(T) - pi/2| < lean_tolerance`` (final_state (..., >= 8))."""
    e = np.asarray(final_state, dtype=float)[..., 3] - HALF_PI
    tol = float(values.get("lean_tolerance", LEAN_TOLERANCE))
    return ~np.asarray(fell, dtype=bool) & np.isfinite(e) & (np.abs(e) < tol)


def tracking_success(fell, final_state, time_to_goal, values: Mapping) -> np.ndarray:
    """Not fallen and within ``goal_tolerance`` of the goal at some control sample."""
    ttg = np.asarray(time_to_goal, dtype=float)
    return ~np.asarray(fell, dtype=bool) & np.isfinite(ttg)


def _balance_criterion(values: Mapping) -> str:
    tol = float(values.get("lean_tolerance", LEAN_TOLERANCE))
    return f"not fallen and |beta(T) - pi/2| < {tol:g} rad at the end T of the run"


def _tracking_criterion(values: Mapping) -> str:
    tol = float(values.get("goal_tolerance", GOAL_TOLERANCE))
    return f"not fallen and within goal_tolerance = {tol:g} m of the goal during the run"


@dataclass(frozen=True)
class TaskSpec:
    """Description of one task.

    Attributes
    ----------
    name : str
        Task name used on the command line.
    keys : dict[str, object]
        Task-specific scenario keys and their defaults (e.g. ``goal_x``).
    make_ref : callable ``(cfg: dict) -> np.ndarray``
        Reference vector from the resolved scenario keys.
    distance : kernel ``distance(s, ref) -> d`` or None
        Distance [m] from the contact point to the goal (component-first arrays).
    start : dict[str, float]
        Default initial state (keys of :data:`gyrover.model.STATE_NAMES` with a 0 suffix).
    duration : float
        Default duration [s].
    summary : callable ``(final_state (8,), ref) -> dict`` or None
        Extra summary figures computed from the final state.
    success : callable ``(fell, final_state, time_to_goal, values) -> bool array``
        The task's success criterion over a batch (``values``: the scenario keys).
    criterion : callable ``(values) -> str``
        The criterion in words, for summaries and reports.
    """

    name: str
    keys: dict = field(default_factory=dict)
    make_ref: Callable[[dict], np.ndarray] = lambda cfg: np.zeros(1)
    distance: Callable | None = None
    start: dict = field(default_factory=dict)
    duration: float = 15.0
    summary: Callable | None = None
    describe: str = ""
    success: Callable = tracking_success
    criterion: Callable[[Mapping], str] = _tracking_criterion

    def judge(self, fell, reason, final_state, time_to_goal, values: Mapping) -> np.ndarray:
        """The success criterion applied to what a run reports: ``fell`` and the end
        ``reason`` (a run that went ``"non_finite"`` fails as a fall does), the final
        state and the time to goal. ``gyrover run`` and every study call this, so a
        criterion is written once, in :attr:`success`."""
        failed = np.asarray(fell, dtype=bool) | (np.asarray(reason) == "non_finite")
        return self.success(failed, final_state, time_to_goal, values)

    @property
    def is_tracking(self) -> bool:
        """Whether the task has a goal (a distance to it)."""
        return self.distance is not None


BALANCE_CRITERION = _balance_criterion
