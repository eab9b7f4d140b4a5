"""Symbolic expressions evaluated numerically with the same bits on every CPU.

``sympy.lambdify(..., "numpy")`` calls numpy's ``sin``/``cos`` (SIMD approximations
that differ by CPU in the last bit, docs/numerics.md) and writes ``x**2`` as a power
(``pow`` of the C library, whose last bit may differ between its FMA and plain
variants). :func:`lambdify_fixed` prints the same expression with the project's own
elementary functions (:mod:`gyrover.elementary`, correctly rounded operations only),
integer powers as products, ``sqrt`` as the IEEE square root, and refuses any other
function, so the generated code is a fixed sequence of IEEE operations.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..elementary import atan2_k, cos_k, exp_k, log_k, sin_k, tanh_k

__all__ = ["lambdify_fixed", "UnsupportedExpressionError"]


class UnsupportedExpressionError(ValueError):
    """The expression holds a function or power with no fixed-bits evaluation here."""


def _printer_class():
    from sympy.printing.pycode import PythonCodePrinter

    class FixedPrinter(PythonCodePrinter):
        """Python code of IEEE operations and gyrover's elementary functions only."""

        _FUNCS = {"sin": "sin_k", "cos": "cos_k", "exp": "exp_k", "log": "log_k",
                  "tanh": "tanh_k", "atan2": "atan2_k"}

        def _print_Function(self, expr):
            name = type(expr).__name__
            if name not in self._FUNCS:
                raise UnsupportedExpressionError(f"no fixed-bits evaluation of {name}()")
            return f"{self._FUNCS[name]}({', '.join(self._print(a) for a in expr.args)})"

        def _print(self, expr, **kw):
            import sympy as sp

            # every function through _print_Function, those PythonCodePrinter knows too
            if isinstance(expr, sp.Function) and not isinstance(expr, sp.Abs):
                return self._print_Function(expr)
            return super()._print(expr, **kw)

        def _print_Abs(self, expr):
            return f"abs({self._print(expr.args[0])})"  # exact

        def _print_Pow(self, expr, rational=False):
            base, e = expr.as_base_exp()
            b = self.parenthesize(base, 100)  # always parenthesised
            if e.is_Integer:
                k = int(e)
                if k == 0:
                    return "1.0"
                prod = "*".join([f"({b})"] * abs(k))
                return f"({prod})" if k > 0 else f"(1.0/({prod}))"
            if e == 0.5 or (e.is_Rational and e.p == 1 and e.q == 2):
                return f"sqrt_ieee({self._print(base)})"
            if e.is_Rational and e.p == -1 and e.q == 2:
                return f"(1.0/sqrt_ieee({self._print(base)}))"
            raise UnsupportedExpressionError(f"no fixed-bits evaluation of the power {expr}")

        def _print_MatrixBase(self, expr):
            rows = (", ".join(self._print(v) for v in expr.row(i)) for i in range(expr.rows))
            return "[" + ", ".join(f"[{r}]" for r in rows) + "]"

        _print_ImmutableDenseMatrix = _print_MutableDenseMatrix = _print_MatrixBase

        def _print_Mod(self, expr):
            raise UnsupportedExpressionError("no fixed-bits evaluation of Mod")

    return FixedPrinter


def _scalar(f: Callable) -> Callable:
    def g(*a):
        return f(*(np.asarray(x, dtype=float) for x in a))
    return g


_NAMESPACE = {
    "sin_k": _scalar(sin_k), "cos_k": _scalar(cos_k), "exp_k": _scalar(exp_k),
    "log_k": _scalar(log_k), "tanh_k": _scalar(tanh_k), "atan2_k": _scalar(atan2_k),
    "sqrt_ieee": np.sqrt,  # IEEE 754 prescribes the square root's bits
}


def lambdify_fixed(args: Sequence, expr, *, cse: bool = True) -> Callable:
    """``sympy.lambdify(args, expr)`` whose results have the same bits on every CPU
    (module docstring). Matrices come back as nested lists of floats, like
    ``lambdify``'s ``"math"`` module; wrap them in ``np.array``.

    Raises :class:`UnsupportedExpressionError` for a function other than sin, cos, exp,
    log, tanh, atan2, abs, or a power other than an integer or +-1/2.
    """
    import sympy as sp

    return sp.lambdify(args, expr, modules=[_NAMESPACE], printer=_printer_class()(),
                       cse=cse)
