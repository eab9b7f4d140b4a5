"""gyrover.studies.grids: the LO:HI:N, A,B,C, LO:HI and NAME=SPEC parsers and their bad input."""

from __future__ import annotations

import numpy as np
import pytest

from gyrover.studies import grids as study


@pytest.mark.parametrize("spec, expect", [
    ("2.5:6:15", np.linspace(2.5, 6, 15)), ("3", [3.0]), ("1,2,4", [1.0, 2.0, 4.0]),
    ("-1:1:3", [-1.0, 0.0, 1.0]), ("2:2:1", [2.0]),
])
def test_parse_grid(spec, expect):
    np.testing.assert_allclose(study.parse_grid(spec), expect)


@pytest.mark.parametrize("spec", ["2:1:x", "1:2", "1:2:0", "3:1:4", "nan", "1:inf:3", "",
                                  "a,b", "1:2:3:4", "1:2:1"])
def test_parse_grid_rejects(spec):
    with pytest.raises(ValueError):
        study.parse_grid(spec, "k3")


def test_parse_interval_and_assignment():
    assert study.parse_interval("-1:2") == (-1.0, 2.0)
    assert study.parse_interval("0.5") == (0.5, 0.5)
    assert study.parse_assignment("k3 = 2:3:4") == ("k3", "2:3:4")
    for bad in ("2:1", "x:1", "1:2:3"):
        with pytest.raises(ValueError):
            study.parse_interval(bad)
    for bad in ("k3", "=1"):
        with pytest.raises(ValueError):
            study.parse_assignment(bad)

