"""Control laws, one module per law (paper Secs. 4-7).

Every law is a :class:`~gyrover.control.base.Controller`: a kernel
``law(t, s, pc, g, ref, cs, u)`` that writes the plant input ``u`` from the state ``s``
(component-first, see :mod:`gyrover._jit`), the controller's model parameters ``pc``,
its gain vector ``g``, the task reference ``ref`` and its own memory ``cs``.
"""

from .base import Controller, UnknownControllerError
from .registry import CONTROLLERS, get_controller, list_controllers

__all__ = ["Controller", "CONTROLLERS", "UnknownControllerError", "get_controller",
           "list_controllers"]
