"""Every control law, by (task, name): an explicit registry.

A law is added by writing its module and one entry in :data:`CONTROLLERS`; nothing
registers itself on import.
"""

from __future__ import annotations

from . import balance, balance_improved, line, lqr, position, route, stand
from .base import Controller, UnknownControllerError

__all__ = ["CONTROLLERS", "get_controller", "list_controllers"]

#: Every controller, keyed by ``(task, name)``.
CONTROLLERS: dict[tuple[str, str], Controller] = {
    (c.task, c.name): c
    for c in (
        balance.PAPER, balance_improved.IMPROVED, lqr.LQR,
        position.PAPER, position.PAPER_TANH, position.IMPROVED,
        line.PAPER, line.PAPER_TANH, line.IMPROVED,
        route.PAPER, route.IMPROVED,
        *stand.CONTROLLERS,
    )
}


def get_controller(task: str, name: str) -> Controller:
    """The controller ``name`` for ``task``; raises :class:`UnknownControllerError`."""
    try:
        return CONTROLLERS[(task, name)]
    except KeyError:
        names = sorted(n for t, n in CONTROLLERS if t == task)
        raise UnknownControllerError(
            f"unknown controller {name!r} for task {task!r} (choose from {', '.join(names)})"
        ) from None


def list_controllers(task: str | None = None) -> list[Controller]:
    """The controllers of ``task`` (all with None), sorted by (task, name)."""
    return [c for (t, _), c in sorted(CONTROLLERS.items()) if task is None or t == task]
