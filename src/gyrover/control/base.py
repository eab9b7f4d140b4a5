"""The controller interface (the registry is :mod:`gyrover.control.registry`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel

__all__ = ["Controller", "UnknownControllerError", "C_UNUSED"]

#: The one memory slot of a law without memory (``n_memory = 1``): written 0 at t = 0.
C_UNUSED = 0


class UnknownControllerError(KeyError, ValueError):
    """No controller of that name for that task."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it plain
        return str(self.args[0])


@dataclass(frozen=True)
class Controller:
    """A control law bound to a plant type.

    Attributes
    ----------
    task : str
        ``"balance"``, ``"position"``, ``"line"`` or ``"route"``.
    name : str
        ``"paper"``, ``"paper-tanh"``, ``"improved"``, ...
    plant : str
        ``"torque"`` (u = [u1, u2] of eq. 1) or ``"velocity"`` (u = [u_alpha, u_gamma] of eq. 18).
    gains : type[BaseModel]
        Validated gain model; its fields, in order, form the gain vector ``g``.
    law : callable
        Kernel ``law(t, s, pc, g, ref, cs, u)``; writes ``u[0], u[1]``.
    init : callable
        Kernel ``init(s, pc, g, ref, cs)``; writes the controller memory at t = 0.
    n_memory : int
        Length of the memory vector ``cs``.
    describe : str
        One line for listings and reports.
    lanes : bool
        Declares that the law has a SIMD lane implementation in the lane driver
        (:mod:`gyrover.engine.lanes`); used when the robot declares it too.
    """

    task: str
    name: str
    plant: str
    gains: type[BaseModel]
    law: Callable
    init: Callable
    n_memory: int = 1
    describe: str = ""
    extra: dict = field(default_factory=dict)
    lanes: bool = False

    def gain_vector(self, gains: BaseModel | None = None) -> np.ndarray:
        """The gains as a float vector, fields in order (the layout
        :func:`gyrover.layout.field_index` names)."""
        gains = gains if gains is not None else self.gains()
        return np.array([float(getattr(gains, k)) for k in type(gains).model_fields],
                        dtype=float)
