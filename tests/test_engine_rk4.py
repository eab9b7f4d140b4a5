"""One explicit Runge-Kutta from a tableau (gyrover.engine.rk4): the classical tableau
is RK4 (closed forms), the stages are the textbook operations, numpy and numba agree."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from gyrover._jit import kernel
from gyrover.engine.rk4 import RK4, Tableau, make_step


@kernel
def _linear(pp, hp, s, u, ds):  # s' = A s with A = [[l1, 0], [1, l2]]
    ds[0] = pp[0] * s[0]
    ds[1] = s[0] + pp[1] * s[1]


@kernel
def _logistic(pp, hp, s, u, ds):  # s' = s (1 - s)
    ds[0] = s[0] * (1.0 - s[0])


STEP_LIN = make_step(_linear)
STEP_LOG = make_step(_logistic)


def test_tableau_is_classical_rk4():
    A = RK4.dense_a()
    b = np.array(RK4.weights) / RK4.denominator
    c = A.sum(axis=1)
    np.testing.assert_array_equal(c, [0, 0.5, 0.5, 1])
    # the order conditions up to order 4
    assert b.sum() == pytest.approx(1.0)
    assert b @ c == pytest.approx(1 / 2)
    assert b @ c**2 == pytest.approx(1 / 3)
    assert b @ (A @ c) == pytest.approx(1 / 6)
    assert b @ c**3 == pytest.approx(1 / 4)
    assert b @ (c * (A @ c)) == pytest.approx(1 / 8)
    assert b @ (A @ c**2) == pytest.approx(1 / 12)
    assert b @ (A @ (A @ c)) == pytest.approx(1 / 24)
    with pytest.raises(ValueError):
        Tableau(a=((), (0.5, 0.1)), weights=(1.0, 1.0), denominator=2.0)


def test_one_step_of_a_scalar_linear_ode_is_the_taylor_polynomial():
    # for s' = l s one RK4 step multiplies s by 1 + z + z^2/2 + z^3/6 + z^4/24, z = l h
    for lam, h in ((-2.0, 0.1), (0.7, 0.25), (-30.0, 1e-3)):
        s = np.array([1.0, 0.0])
        K, tmp = np.zeros((4, 2)), np.zeros(2)
        STEP_LIN(np.array([lam, 0.0]), np.zeros(1), s, np.zeros(2), h, K, tmp)
        z = lam * h
        assert s[0] == pytest.approx(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24, rel=1e-15)


def test_fourth_order_convergence_on_the_logistic_equation():
    exact = 1.0 / (1.0 + 9.0 * math.exp(-2.0))  # s(0) = 0.1, s(2)
    errs = []
    for n in (10, 20, 40):
        s = np.array([0.1])
        K, tmp = np.zeros((4, 1)), np.zeros(1)
        for _ in range(n):
            STEP_LOG(np.zeros(1), np.zeros(1), s, np.zeros(1), 2.0 / n, K, tmp)
        errs.append(abs(s[0] - exact))
    ratios = [errs[i] / errs[i + 1] for i in range(2)]
    assert all(14 < r < 18 for r in ratios), ratios  # 2^4 = 16


@njit
def _steps_nb(pp, s, h, n):
    K = np.zeros((4, 2))
    tmp = np.zeros(2)
    for _ in range(n):
        STEP_LIN(pp, pp, s, pp, h, K, tmp)
    return s


def test_batch_numpy_and_numba_give_the_same_bits():
    rng = np.random.default_rng(0)
    S = rng.normal(size=(2, 50))  # component-first batch of 50
    P = np.stack([rng.uniform(-3, 0, 50), rng.uniform(-3, 0, 50)])
    K, tmp = np.zeros((4, 2, 50)), np.zeros((2, 50))
    s_np = S.copy()
    for _ in range(7):
        STEP_LIN(P, np.zeros(1), s_np, np.zeros(2), 0.05, K, tmp)
    for i in range(50):
        s1 = _steps_nb(np.ascontiguousarray(P[:, i]), S[:, i].copy(), 0.05, 7)
        np.testing.assert_array_equal(s1, s_np[:, i])
