"""Params: defaults, the thin-disk default I_z = 2 I_x, validation, immutability."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from gyrover.params import PHYS_NAMES, Params

FIELDS = ("m", "R", "Ix", "Iz", "g")


def test_defaults():
    p = Params()
    assert p.m == 7.0
    assert p.R == 0.17
    assert p.Ix == pytest.approx(7.0 * 0.17**2 / 4.0, rel=1e-15)  # thin disk: I_x = m R^2 / 4
    assert p.g == 9.81
    assert p.Iz == 2.0 * p.Ix


def test_iz_defaults_to_twice_ix():
    assert Params(Ix=0.3).Iz == 0.6
    assert Params(Ix=0.3, Iz=None).Iz == 0.6
    # an explicit value is kept, also one that is not 2 Ix
    assert Params(Ix=0.3, Iz=0.39).Iz == 0.39


def test_replace_keeps_thin_disk_default_tied_and_explicit_iz_kept():
    p = Params()
    q = p.replace(Ix=0.2)
    assert q.Ix == 0.2 and q.Iz == 0.4
    r = Params(Iz=0.07).replace(Ix=0.2)
    assert r.Iz == 0.07
    assert p.replace(m=3.0).m == 3.0 and p.m == 7.0  # copy, the original unchanged
    with pytest.raises(ValueError):
        p.replace(R=-1.0)


def test_as_array_order():
    p = Params(m=1.5, R=0.2, Ix=0.03, Iz=0.05, g=9.0)
    assert PHYS_NAMES == FIELDS
    np.testing.assert_array_equal(p.as_array(), [1.5, 0.2, 0.03, 0.05, 9.0])
    assert p.as_array().dtype == float


def test_reduced_coefficients_general_iz():
    p = Params(m=2.0, R=0.5, Ix=0.1, Iz=0.13, g=10.0)
    M22 = 0.1 + 2.0 * 0.25
    assert p.M22 == pytest.approx(M22, rel=1e-15)
    assert p.Gm == pytest.approx(2.0 * 10.0 * 0.5 / M22, rel=1e-15)
    assert p.Im == pytest.approx((0.13 - 0.1 + 0.5) / M22, rel=1e-15)
    assert p.Jm == pytest.approx((0.13 + 0.5) / M22, rel=1e-15)
    # thin disk: the paper's I_m = (Ix + mR^2)/M22 = 1 and J_m = (2Ix + mR^2)/M22
    t = Params(m=2.0, R=0.5, Ix=0.1, g=10.0)
    assert t.Im == pytest.approx((0.1 + 0.5) / M22, rel=1e-15)
    assert t.Jm == pytest.approx((0.2 + 0.5) / M22, rel=1e-15)


BAD = [-1.0, 0.0, -0.0, math.nan, math.inf, -math.inf, "1.0", "abc", True, [1.0], None]


# (Iz=None is not bad: it means the default 2*Ix)
@pytest.mark.parametrize("name, bad", [(n, b) for n in FIELDS for b in BAD
                                       if not (n == "Iz" and b is None)])
def test_bad_values_raise(name, bad):
    with pytest.raises(ValueError):
        Params(**{name: bad})


@pytest.mark.parametrize("name", FIELDS)
def test_numpy_and_int_values_accepted(name):
    p = Params(**{name: np.float64(2.5)})
    assert getattr(p, name) == 2.5 and type(getattr(p, name)) is float
    p = Params(**{name: 3})
    assert getattr(p, name) == 3.0 and type(getattr(p, name)) is float


def test_validation_error_is_value_error():
    with pytest.raises(ValidationError):
        Params(m=-1.0)
    assert issubclass(ValidationError, ValueError)


@pytest.mark.parametrize("key", ["mass", "radius", "I_x", "Iy", "k1"])
def test_unknown_keys_raise(key):
    with pytest.raises(ValueError):
        Params(**{key: 1.0})


@pytest.mark.parametrize("name", FIELDS)
def test_frozen(name):
    p = Params()
    before = getattr(p, name)
    with pytest.raises(ValidationError):
        setattr(p, name, 1.0)
    assert getattr(p, name) == before


def test_hashable_and_equal():
    assert Params() == Params()
    assert hash(Params()) == hash(Params())
    assert Params() != Params(m=8.0)
