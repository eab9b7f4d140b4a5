"""Explicit Runge-Kutta from a Butcher tableau; the engines use classical RK4.

:func:`make_step` binds a tableau and a derivative kernel ``deriv(pp, hp, s, u, ds)`` into
one kernel ``step(pp, hp, s, u, h, K, tmp)`` that advances ``s`` in place by one step
``h`` under the held input ``u`` (component-first, a batch or one run). The stages are
composed from the tableau when the step is bound (one kernel per stage); zero entries are
skipped, so the classical tableau executes exactly ``s + (h/2) k1``, ``s + (h/2) k2``,
``s + h k3`` and ``s + (h/6) (k1 + 2 k2 + 2 k3 + k4)``: the weights are kept as integers over one
denominator so that the combination is the textbook one, operation for operation.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._jit import kernel
from .ops import axpy_k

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


def _stage_input(terms: tuple[tuple[int, float], ...]) -> Callable | None:
    """Kernel ``f(s, h, K, tmp) -> x``: ``x = s + (a h) K[m] + ...`` over ``terms``
    ``(m, a)`` in order, accumulated in ``tmp`` (``s`` itself when there are none)."""
    if not terms:
        return None
    (m0, a0), rest = terms[0], terms[1:]

    @kernel
    def first(s, h, K, tmp):
        axpy_k(tmp, s, a0 * h, K[m0])
        return tmp

    f = first
    parts = [first]
    for m, a in rest:
        f = _more(f, m, a)
        parts.append(f)
    f.parts = tuple(parts[:-1])  # the inner kernels, renamed with the step (make_step)
    return f


def _more(prev: Callable, m: int, a: float) -> Callable:
    @kernel
    def more(s, h, K, tmp):
        x = prev(s, h, K, tmp)
        axpy_k(tmp, x, a * h, K[m])
        return tmp

    return more


@kernel
def _no_stages(pp, hp, s, u, h, K, tmp):
    return


def _weighted(weights: tuple[float, ...]) -> list[Callable]:
    """Kernels ``f(K, j) -> w[0] K[0, j] + w[1] K[1, j] + ...`` (summed left to right),
    the weights closure constants (a global weight array would be read through a
    pointer LLVM cannot prove untouched by the stores around it); the last is the sum."""
    w0, k0 = weights[0], 0  # the first stage's weight and index

    @kernel
    def first(K, j):
        return w0 * K[k0, j]

    made = [first]
    for i, w in enumerate(weights[1:], 1):
        made.append(_weighted_more(made[-1], i, w))
    return made


def _weighted_more(prev: Callable, i: int, w: float) -> Callable:
    @kernel
    def more(K, j):
        return prev(K, j) + w * K[i, j]

    return more


def _chain(prev: Callable, deriv: Callable, i: int, x_of: Callable | None) -> Callable:
    """Kernel running the stages before ``i`` (``prev``) then stage ``i``: ``K[i] =
    deriv(x_i)``, ``x_i`` from :func:`_stage_input` (``s`` for the first stage)."""
    if x_of is None:
        @kernel
        def stage(pp, hp, s, u, h, K, tmp):
            prev(pp, hp, s, u, h, K, tmp)
            deriv(pp, hp, s, u, K[i])
    else:
        @kernel
        def stage(pp, hp, s, u, h, K, tmp):
            prev(pp, hp, s, u, h, K, tmp)
            deriv(pp, hp, x_of(s, h, K, tmp), u, K[i])
    return stage


def make_step(deriv: Callable, tableau: Tableau = RK4) -> Callable:
    """The kernel ``step(pp, hp, s, u, h, K, tmp)`` of ``tableau`` for ``deriv``.

    ``K`` is a workspace of shape ``(stages,) + s.shape``, ``tmp`` one of ``s.shape``.
    The stages are composed when the step is bound (one kernel per stage, no loop over
    stages in the compiled code: a loop there would keep the lane driver's loop over
    runs from being the innermost one, which LLVM vectorises).
    """
    A = tableau.dense_a()
    den = float(tableau.denominator)
    stages = _no_stages
    made = []
    for i in range(tableau.stages):
        terms = tuple((m, float(A[i, m])) for m in range(i) if A[i, m] != 0.0)
        x_of = _stage_input(terms)
        stages = _chain(stages, deriv, i, x_of)
        made += [stages] + ([x_of, *getattr(x_of, 'parts', ())] if x_of is not None else [])
    run_stages = stages
    sums = _weighted(tuple(float(w) for w in tableau.weights))
    made += sums
    weighted = sums[-1]
    # names of their own (see gyrover.engine.loop.unique_names): the stage closures of
    # two derivatives must not share compiled symbol names
    ref = f"{getattr(deriv, '__module__', '')}:{getattr(deriv, '__qualname__', '')} {tableau!r}"
    suffix = hashlib.sha256(ref.encode()).hexdigest()[:12]
    for f in made:
        fn = getattr(f, "py_func", f)
        fn.__qualname__ = f"{fn.__qualname__}_{suffix}"

    @kernel
    def step(pp, hp, s, u, h, K, tmp):
        run_stages(pp, hp, s, u, h, K, tmp)
        hb = h / den
        for j in range(s.shape[0]):  # s + (h / den) (w0 k1 + w1 k2 + ...), as combine_k
            s[j] = s[j] + hb * weighted(K, j)

    return step
