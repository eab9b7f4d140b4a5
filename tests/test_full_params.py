"""FullParams: validation and derived quantities."""

import math

import pytest

from gyrover.full.params import FullParams


def test_defaults_and_derived():
    p = FullParams()
    assert p.m == pytest.approx(7.0)
    assert p.h == pytest.approx(p.Iz_f * p.flywheel_rate)
    assert p.A_prime == pytest.approx(p.Ix_w + p.Ix_i + p.m_i * p.l_i**2 + p.Ix_f
                                      + p.m_f * p.l_f**2)
    # the default flywheel is well above the standstill threshold
    assert p.h**2 > p.m * p.g * p.R * p.A_prime
    assert p.vector().shape == (14,)
    dp = p.disk_params()
    assert dp.m == pytest.approx(p.m) and dp.Ix == pytest.approx(p.A_prime)


@pytest.mark.parametrize("change, match", [
    ({"m_w": -1.0}, "greater than 0"),
    ({"m_w": float("nan")}, "finite"),
    ({"m_w": "heavy"}, "number"),
    ({"m_w": True}, "number"),
    ({"Iz_f": 1.0}, "twice the transverse"),
    ({"l_i": 0.2}, "inside the wheel"),
    ({"beta_a0": 1.5}, "tilt range"),
    ({"tilt_locked": "yes"}, "true or false"),
    ({"tilt_max": 2.0}, "less than or equal"),
    ({"bogus": 1.0}, "Extra inputs"),
])
def test_rejects_impossible(change, match):
    with pytest.raises(ValueError, match=match):
        FullParams(**change)


def test_frozen():
    p = FullParams()
    with pytest.raises(ValueError):
        p.m_w = 3.0
    assert p.replace(m_w=3.0).m_w == 3.0
    assert math.isclose(p.replace(m_w=3.0).m, 7.5)
