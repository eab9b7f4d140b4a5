"""Named indices for the flat vectors the kernels read (state, parameters, gains, reference,
memory, inputs).

The kernels take plain float vectors, so a quantity is a position in a vector. Positions
are written by name, never as a literal: module-level ``int`` constants, which the numba
engine freezes into the compiled code as constant indices
and the numpy engine uses as plain indices. A gain vector is built from a pydantic model's
fields in order (:meth:`gyrover.control.base.Controller.gain_vector`), so its indices are
derived from the model here: reordering the fields moves the indices with them and cannot
change a law. ``tests/test_kernel_names.py`` rejects literal integer subscripts in kernels.
"""

from __future__ import annotations

from collections.abc import Iterable

from pydantic import BaseModel

__all__ = ["field_index", "name_index"]


def name_index(names: Iterable[str]) -> dict[str, int]:
    """``{name: position}`` for a sequence of distinct names."""
    out: dict[str, int] = {}
    for i, n in enumerate(names):
        if n in out:
            raise ValueError(f"name {n!r} appears twice")
        out[n] = i
    return out


def field_index(model: type[BaseModel], base: type[BaseModel] | None = None) -> dict[str, int]:
    """``{field: position}`` of a pydantic model's fields in the gain-vector order.

    The order is that of ``model.model_fields`` (a subclass's fields follow its parent's),
    the order in which ``gain_vector`` stacks them. With ``base``, checks that ``model``'s
    vector starts with ``base``'s fields at their positions, so that a kernel written for
    ``base``'s indices reads ``model``'s vector right (raises ``TypeError`` otherwise).
    """
    idx = name_index(model.model_fields)
    if base is not None:
        bad = {k: (i, idx.get(k)) for k, i in field_index(base).items() if idx.get(k) != i}
        if bad:
            raise TypeError(f"{model.__name__} does not extend {base.__name__}'s gain layout "
                            f"(field: (position in base, in model)): {bad}")
    return idx
