"""Tasks: what a run is asked to do, one module each (balance, position, line, route).

The registry :data:`TASKS` is explicit: a task is added by writing its module and one
entry here. See :class:`~gyrover.tasks.base.TaskSpec` for what a task defines, its
success criterion included.
"""

from __future__ import annotations

from . import balance, line, position, route
from .base import GOAL_TOLERANCE, LEAN_TOLERANCE, TaskSpec

__all__ = ["TaskSpec", "TASKS", "get_task", "task_names", "GOAL_TOLERANCE", "LEAN_TOLERANCE"]

#: Every task, by name.
TASKS: dict[str, TaskSpec] = {t.name: t for t in (balance.TASK, position.TASK, line.TASK,
                                                  route.TASK)}


def task_names() -> tuple[str, ...]:
    """The task names, in registry order."""
    return tuple(TASKS)


def get_task(name: str) -> TaskSpec:
    """The task ``name``; raises ``ValueError`` listing the known tasks."""
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r} (choose from {', '.join(TASKS)})") from None
