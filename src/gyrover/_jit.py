"""One definition, two executions.

Every piece of physics and every control law in gyrover is written once, as a
function of arrays in *component-first* layout (``s[3]`` is beta for one run or a
whole batch), using only numpy ufuncs, arithmetic and :func:`where`. Decorated with
:func:`kernel`, such a function runs as ordinary numpy code when called from Python
(vectorised over any trailing batch shape) and compiles to scalar machine code when
called from a numba-compiled loop (see :mod:`gyrover.batch`). Both engines therefore
execute the same definitions.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numpy as np
from numba import types
from numba.extending import overload, register_jitable

from ._isa import configure

configure()  # before numba builds its code generator: the vector width (gyrover/_isa.py)

__all__ = ["kernel", "where"]

F = TypeVar("F", bound=Callable)


def kernel(fn: F) -> F:
    """Mark ``fn`` as an array-agnostic kernel usable from numpy and from numba."""
    return register_jitable(fn)  # type: ignore[return-value]


def where(cond, a, b):
    """``np.where(cond, a, b)`` in numpy; a scalar branch (no allocation) under numba."""
    return np.where(cond, a, b)


@overload(where)
def _where_nb(cond, a, b):
    if isinstance(cond, types.Array):
        return lambda cond, a, b: np.where(cond, a, b)

    def impl(cond, a, b):
        return a if cond else b

    return impl
