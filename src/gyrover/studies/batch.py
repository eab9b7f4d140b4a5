"""What every batch study shares: the engine arguments, the success criterion, the cost.

A study judges a run by its task's criterion (:class:`gyrover.tasks.TaskSpec.judge`, the
one ``gyrover run`` uses too); nothing here defines a criterion of its own.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..scenario import Scenario, engine_kwargs

__all__ = ["batch_kwargs", "success", "criterion", "steps_taken"]


def batch_kwargs(sc: Scenario, duration: float | None = None) -> dict[str, Any]:
    """:func:`gyrover.scenario.engine_kwargs` for a study (sampled control only)."""
    if not sc.sim.control_period > 0:
        raise ValueError("studies run sampled control: control_period must be > 0")
    return engine_kwargs(sc, duration)


def success(sc: Scenario, r, **values: Any) -> np.ndarray:
    """The task's success criterion (:mod:`gyrover.tasks`) over a batch result; ``values``
    override scenario keys (e.g. ``lean_tolerance``)."""
    return sc.task.judge(r.fell, r.reason, r.final_state, r.time_to_goal,
                         {**sc.values, **values})


def criterion(sc: Scenario, duration: float, stop_at_goal: bool = False, **values: Any) -> str:
    """The task's criterion in words, with the run length and the stop-at-goal rule."""
    text = f"{sc.task.criterion({**sc.values, **values})} (T = {duration:g} s)"
    return text + ("; runs end at the goal" if stop_at_goal else "")


def steps_taken(r, duration: float, control_period: float, stop_at_goal: bool = False) -> int:
    """Trajectory-steps (control samples) a batch actually simulated: every run ends at its
    ``t_end`` (the duration, a fall, a non-finite state, or with ``stop_at_goal`` its
    goal sample); ``duration`` and ``stop_at_goal`` serve results without ``t_end``."""
    if getattr(r, "t_end", None) is not None:
        return int(np.sum(np.round(np.asarray(r.t_end) / control_period)))
    t = np.where(r.fell, r.t_fall, duration)
    if stop_at_goal:
        t = np.where(~r.fell & np.isfinite(r.time_to_goal), r.time_to_goal, t)
    return int(np.sum(np.round(t / control_period)))


def _clean(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)

