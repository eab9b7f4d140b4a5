"""gyrover.layout: gain indices derived from the models' fields, and the named indices of
every law module agree with the fields they are named after."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from pydantic import BaseModel

from gyrover.control import list_controllers
from gyrover.layout import field_index, name_index


class _A(BaseModel):
    a: float = 1.0
    b: float = 2.0


class _B(_A):
    c: float = 3.0


class _Other(BaseModel):
    b: float = 2.0
    a: float = 1.0
    c: float = 3.0


def test_field_index_follows_the_field_order_and_checks_the_base():
    assert field_index(_A) == {"a": 0, "b": 1}
    assert field_index(_B, base=_A) == {"a": 0, "b": 1, "c": 2}
    with pytest.raises(TypeError, match="does not extend"):
        field_index(_Other, base=_A)
    with pytest.raises(ValueError, match="twice"):
        name_index(["x", "y", "x"])


@pytest.mark.parametrize("c", list_controllers(), ids=lambda c: f"{c.task}/{c.name}")
def test_the_gain_vector_is_laid_out_as_field_index_says(c):
    gains = c.gains()
    v = c.gain_vector(gains)
    for name, i in field_index(c.gains).items():
        assert v[i] == float(getattr(gains, name)), (name, i)


#: (module, index dict): every constant ``<dict>_<FIELD>`` of the module is the field's index
_LAYOUTS = [
    ("gyrover.control.balance", "G"), ("gyrover.control.balance_improved", "G"),
    ("gyrover.control.position", "G"), ("gyrover.control.position", "GP"),
    ("gyrover.control.line", "GL"), ("gyrover.control.line", "GP"),
    ("gyrover.control.route", "GR"), ("gyrover.control.route", "GRP"),
    ("gyrover.system.laws", "GM"), ("gyrover.system.laws", "GS"),
]


@pytest.mark.parametrize(("module", "prefix"), _LAYOUTS, ids=lambda x: str(x))
def test_named_gain_indices_are_their_fields(module, prefix):
    mod = importlib.import_module(module)
    idx = getattr(mod, prefix)
    named = {k: v for k, v in vars(mod).items() if k.startswith(prefix + "_")}
    assert named, f"{module} defines no {prefix}_* index"
    fields = {f"{prefix}_{f.upper()}": i for f, i in idx.items()}
    for k, v in named.items():
        assert k in fields and fields[k] == v, (module, k, v)


def test_the_full_robots_parameter_names_are_its_symbols():
    from gyrover.full import derivation as d
    from gyrover.full import names

    for i, n in enumerate(names.PARAM_SYMBOLS):
        assert getattr(names, "FP_" + n.upper()) == i
    assert np.array_equal(sorted(names.PARAM_INDEX.values()),
                          np.arange(len(names.PARAM_SYMBOLS)))
    # the derivation's symbols are these names, in this order
    assert d.PARAM_SYMBOLS is names.PARAM_SYMBOLS
    assert tuple(str(p) for p in d.derive().params) == names.PARAM_SYMBOLS
