"""Explicit Runge-Kutta from a Butcher tableau; the engines use classical RK4.

:func:`make_step` binds a tableau and a derivative kernel ``deriv(pp, hp, s, u, ds)`` into
one kernel ``step(pp, hp, s, u, h, K, tmp)`` that advances ``s`` in place by one step
``h`` under the held input ``u`` (component-first, a batch or one run). The stages are
unrolled from the tableau when the step is compiled; zero entries are skipped, so the
classical tableau executes exactly ``s + (h/2) k1``, ``s + (h/2) k2``, ``s + h k3`` and
``s + (h/6) (k1 + 2 k2 + 2 k3 + k4)``: the weights are kept as integers over one
denominator so that the combination is the textbook one, operation for operation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._jit import kernel
from .ops import axpy_k, combine_k

__all__ = ["Tableau", "RK4", "make_step"]


@dataclass(frozen=True)
class Tableau:
    """An explicit Runge-Kutta method: ``k_i = f(s + h sum_j a[i][j] k_j)``,
    ``s_next = s + (h / denominator) sum_i weights[i] k_i``.

    Attributes
    ----------
    a : tuple of tuples
        Row ``i`` holds ``a[i][0..i-1]`` (strictly lower triangular).
    weights : tuple of float
        Numerators of the weights ``b_i = weights[i] / denominator``.
    denominator : float
    """

    a: tuple[tuple[float, ...], ...]
    weights: tuple[float, ...]
    denominator: float

    def __post_init__(self) -> None:
        s = len(self.weights)
        if len(self.a) != s or any(len(r) != i for i, r in enumerate(self.a)):
            raise ValueError("a must have one row per stage, row i with i entries")

    @property
    def stages(self) -> int:
        return len(self.weights)

    def dense_a(self) -> np.ndarray:
        A = np.zeros((self.stages, self.stages))
        for i, row in enumerate(self.a):
            A[i, :i] = row
        return A


#: Classical fourth-order Runge-Kutta (c = 0, 1/2, 1/2, 1; b = 1/6, 1/3, 1/3, 1/6).
RK4 = Tableau(a=((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)), weights=(1.0, 2.0, 2.0, 1.0),
              denominator=6.0)


def make_step(deriv: Callable, tableau: Tableau = RK4) -> Callable:
    """The kernel ``step(pp, hp, s, u, h, K, tmp)`` of ``tableau`` for ``deriv``.

    ``K`` is a workspace of shape ``(stages,) + s.shape``, ``tmp`` one of ``s.shape``.
    """
    A = tableau.dense_a()
    W = np.array(tableau.weights)
    den = float(tableau.denominator)
    S = tableau.stages

    @kernel
    def step(pp, hp, s, u, h, K, tmp):
        deriv(pp, hp, s, u, K[0])
        for i in range(1, S):
            x = s
            for m in range(i):
                a = A[i, m]
                if a != 0.0:
                    axpy_k(tmp, x, a * h, K[m])
                    x = tmp
            deriv(pp, hp, x, u, K[i])
        combine_k(s, h / den, W, K)

    return step
