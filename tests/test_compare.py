"""The common objective of the LQR / Prop. 1 comparison."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrover.interop.compare import RHO, lean_cost


def test_lean_cost_closed_form():
    # beta = pi/2 + a e^-t, constant torques: J = a^2 (1 - e^-2T) / 2 + rho (u1^2 + u2^2) T
    a, T = 0.2, 3.0
    t = np.linspace(0.0, T, 30001)
    beta = math.pi / 2 + a * np.exp(-t)
    u1, u2 = np.full_like(t, 0.5), np.full_like(t, -1.0)
    expect = a * a * (1 - math.exp(-2 * T)) / 2 + RHO * 1.25 * T
    assert lean_cost(t, beta, u1, u2) == pytest.approx(expect, rel=1e-8)
