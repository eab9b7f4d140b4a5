"""Tasks: what a run is asked to do (balance, position, line, route).

A :class:`TaskSpec` tells the simulator and the command line how to build the task
reference vector ``ref`` (the ``ref`` argument of every control law) from scenario
keys, how far the robot is from its goal (a kernel, monitored during the run), the
default start, and which extra figures go into the run summary.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

__all__ = ["TaskSpec", "register_task", "get_task", "TASKS"]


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
    """

    name: str
    keys: dict = field(default_factory=dict)
    make_ref: Callable[[dict], np.ndarray] = lambda cfg: np.zeros(1)
    distance: Callable | None = None
    start: dict = field(default_factory=dict)
    duration: float = 15.0
    summary: Callable | None = None
    describe: str = ""


TASKS: dict[str, TaskSpec] = {}


def register_task(t: TaskSpec) -> TaskSpec:
    TASKS[t.name] = t
    return t


def get_task(name: str) -> TaskSpec:
    """The task ``name``; raises ``ValueError`` listing the known tasks."""
    import gyrover.control.balance  # noqa: F401  (registers 'balance')

    for mod in ("position", "line", "route"):
        try:
            __import__(f"gyrover.control.{mod}")
        except ImportError:
            pass
    import gyrover.full.control  # noqa: F401  (registers 'stand')

    if name not in TASKS:
        raise ValueError(f"unknown task {name!r} (choose from {', '.join(sorted(TASKS))})")
    return TASKS[name]


register_task(
    TaskSpec(
        name="balance",
        start={"x0": 0.0, "y0": 0.0, "alpha0": 0.0, "beta0": np.pi / 2 + 0.1, "gamma0": 0.0,
               "alpha_dot0": 0.5, "beta_dot0": 0.0, "gamma_dot0": None},
        duration=15.0,
        describe="stand up: beta -> pi/2 with beta_dot, alpha_dot, gamma_dot -> 0 (Sec. 4)",
    )
)
