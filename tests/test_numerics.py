"""gyrover.numerics: the fixed-order dense algebra and the LQR designs built on it,
against numpy/LAPACK, python-control and scipy; the conserved-quantity reduction; the
checks that refuse a design; and a scan that keeps library linear algebra out."""

from __future__ import annotations

import ast
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.linalg as sla

import gyrover
from gyrover.numerics.lambdify import UnsupportedExpressionError, lambdify_fixed
from gyrover.numerics.linalg import (
    SingularMatrixError,
    cholesky_ok,
    lyap,
    matmul,
    null_space,
    orthonormal_complement,
    solve,
    solve_min_norm,
)
from gyrover.numerics.lqr import LQRDesignError, conserved_quantities, lqr

SRC = Path(gyrover.__file__).parent
RNG = np.random.default_rng(23)


def _controllable(n: int, m: int, rng) -> tuple[np.ndarray, np.ndarray]:
    while True:
        A, B = rng.normal(size=(n, n)), rng.normal(size=(n, m))
        if np.linalg.matrix_rank(control.ctrb(A, B)) == n:
            return A, B


# Tolerances: both sides are backward-stable algorithms on well-conditioned problems of
# order <= 9; they agree to a few hundred ulp of the largest entry.

@pytest.mark.parametrize("n", [1, 3, 9, 30])
def test_matmul_and_solve_against_lapack(n):
    a, b = RNG.normal(size=(n, n)), RNG.normal(size=(n, 4))
    np.testing.assert_allclose(matmul(a, b), a @ b, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(solve(a, b), np.linalg.solve(a, b), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(solve(a, b[:, 0]), np.linalg.solve(a, b[:, 0]), rtol=1e-9,
                               atol=1e-9)


def test_solve_refuses_a_singular_matrix():
    with pytest.raises(SingularMatrixError):
        solve(np.array([[1.0, 2.0], [2.0, 4.0]]), np.ones(2))
    with pytest.raises(ValueError, match="non-finite"):
        solve(np.array([[1.0, np.nan], [0.0, 1.0]]), np.ones(2))


def test_lyapunov_against_scipy():
    a = RNG.normal(size=(6, 6)) - 4 * np.eye(6)
    q = RNG.normal(size=(6, 6))
    q = q @ q.T
    x = lyap(a, q)
    np.testing.assert_allclose(x, sla.solve_continuous_lyapunov(a, -q), rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(a @ x + x @ a.T + q, 0, atol=1e-10)


def test_cholesky_test_of_definiteness():
    assert cholesky_ok(np.diag([1.0, 2.0]))
    assert not cholesky_ok(np.diag([1.0, -1e-12]))
    assert not cholesky_ok(np.array([[1.0, 2.0], [2.0, 1.0]]))


def test_null_space_and_complement():
    m = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0]])
    n = null_space(m)
    assert n.shape == (3, 2)
    np.testing.assert_allclose(m @ n, 0, atol=1e-14)
    u, t = orthonormal_complement(n)
    np.testing.assert_allclose(np.hstack([u, t]).T @ np.hstack([u, t]), np.eye(3), atol=1e-14)
    np.testing.assert_allclose(t.T @ n, 0, atol=1e-14)


def test_least_norm_solution_of_a_rank_deficient_system():
    a = np.array([[1.0, 0.0, 1.0], [0.0, 2.0, 0.0], [1.0, 0.0, 1.0]])
    b = np.array([2.0, 2.0, 2.0])
    np.testing.assert_allclose(solve_min_norm(a, b), np.linalg.pinv(a) @ b, atol=1e-14)
    with pytest.raises(SingularMatrixError):
        solve_min_norm(a, np.array([1.0, 0.0, 0.0]))


@pytest.mark.parametrize("n,m", [(2, 1), (4, 2), (6, 2), (9, 2), (9, 3)])
def test_lqr_equals_control_lqr_and_scipy_on_well_posed_problems(n, m):
    A, B = _controllable(n, m, RNG)
    Q = np.diag(RNG.uniform(0.5, 100, n))
    R = np.diag(RNG.uniform(0.5, 5, m))
    res = lqr(A, B, Q, R)
    K_ref, X_ref, _ = control.lqr(A, B, Q, R)
    np.testing.assert_allclose(res.K, K_ref, rtol=1e-8, atol=1e-9 * np.abs(K_ref).max())
    X_sp = sla.solve_continuous_are(A, B, Q, R)
    np.testing.assert_allclose(res.X, X_sp, rtol=1e-8, atol=1e-9 * np.abs(X_sp).max())
    assert res.W.shape == (0, n) and res.residual < 1e-10
    assert np.linalg.eigvals(A - B @ res.K).real.max() < 0


def test_lqr_of_a_fast_gyroscopic_system():
    # eigenvalues +-4000 i beside +-7 (a fast nutation; the full robot's scales)
    w = 4000.0
    A = np.array([[0, 1, 0, 0], [50.0, 0, 0, w], [0, 0, 0, 1], [0, -w, 0, 0]])
    B = np.array([[0.0], [0.0], [0.0], [300.0]])
    res = lqr(A, B, np.eye(4), np.eye(1))
    K_ref, _, _ = control.lqr(A, B, np.eye(4), np.eye(1))
    np.testing.assert_allclose(res.K, K_ref, rtol=1e-6, atol=1e-7 * np.abs(K_ref).max())


def _with_conserved_quantity():
    # x = (p, v, z), an unstable (p, v) and z' = -v': no input changes v + z
    A = np.array([[0.0, 1.0, 0.0], [2.0, 0.0, 0.0], [-2.0, 0.0, 0.0]])  # z' = -v' + ...
    B = np.array([[0.0], [1.0], [-1.0]])
    return A, B


def test_a_conserved_quantity_is_found_and_removed():
    A, B = _with_conserved_quantity()
    W = conserved_quantities(A, B)
    assert W.shape == (1, 3)
    np.testing.assert_allclose(W @ np.hstack([A, B]), 0, atol=1e-15)
    # as posed, the Riccati problem is ill-posed: its Hamiltonian has eigenvalues on the
    # imaginary axis (a solver's answer, if any, is its rounding)
    H = np.block([[A, -B @ B.T], [-np.eye(3), -A.T]])
    assert np.abs(np.linalg.eigvals(H).real).min() < 1e-7
    res = lqr(A, B, np.eye(3), np.eye(1), settle="orthogonal")
    ev = np.sort(np.linalg.eigvals(A - B @ res.K).real)
    assert abs(ev[-1]) < 1e-12 and ev[-2] < -0.1  # the conserved mode stays at 0
    # on the invariant subspace w x = 0 the gain is the LQR of the reduced model
    T = res.T
    Kr, _, _ = control.lqr(T.T @ A @ T, T.T @ B, T.T @ T, np.eye(1))
    np.testing.assert_allclose(res.K @ T, Kr, rtol=1e-9)


def test_settle_puts_the_conserved_quantity_into_the_given_equilibrium():
    A, B = _with_conserved_quantity()
    xe = np.array([0.0, 0.0, 1.0])  # z alone: A xe = 0
    res = lqr(A, B, np.eye(3), np.eye(1), settle=xe)
    np.testing.assert_allclose(res.K @ xe, 0, atol=1e-15)
    # the gain on w x = 0 is the same whatever the settling direction
    ortho = lqr(A, B, np.eye(3), np.eye(1), settle="orthogonal")
    np.testing.assert_allclose(res.K @ res.T, ortho.K @ res.T, rtol=1e-12)
    assert abs(ortho.K @ xe)[0] > 0.1
    # by default: the model's equilibrium that carries the conserved quantity (z alone)
    np.testing.assert_array_equal(lqr(A, B, np.eye(3), np.eye(1)).K, res.K)
    with pytest.raises(ValueError, match="equilibria"):
        lqr(A, B, np.eye(3), np.eye(1), settle=np.array([1.0, 0.0, 0.0]))


def test_no_stabilising_gain_is_one_clear_error():
    # an unstable mode that no input reaches
    A = np.array([[1.0, 0.0], [0.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(LQRDesignError, match="the test model"):
        lqr(A, B, np.eye(2), np.eye(1), what="the test model")


def test_bad_weights_are_refused():
    A, B = _controllable(3, 1, RNG)
    with pytest.raises(ValueError, match="positive definite"):
        lqr(A, B, np.eye(3), -np.eye(1))
    with pytest.raises(ValueError, match="symmetric"):
        lqr(A, B, np.triu(np.ones((3, 3))), np.eye(1))
    with pytest.raises(ValueError, match="shape"):
        lqr(A, B, np.eye(2), np.eye(1))


def test_lambdify_fixed_matches_sympy_and_refuses_what_it_cannot_fix():
    import sympy as sp

    x, y = sp.symbols("x y")
    e = sp.Matrix([[sp.sin(x) ** 2 * y, sp.cos(x) / y ** 3], [sp.sqrt(x + y), 1 / sp.sqrt(y)]])
    got = np.array(lambdify_fixed((x, y), e)(0.3, 1.7), dtype=float)
    ref = np.array(sp.lambdify((x, y), e, "numpy")(0.3, 1.7), dtype=float)
    np.testing.assert_allclose(got, ref, rtol=4e-16)  # each function within 1 ulp
    with pytest.raises(UnsupportedExpressionError):
        lambdify_fixed((x,), sp.tan(x))
    with pytest.raises(UnsupportedExpressionError):
        lambdify_fixed((x,), x ** sp.Rational(1, 3))


# --- no library linear algebra where a gain's bits are made --------------------------

#: the modules whose code computes gains and linearisations that feed a simulation
DESIGN_MODULES = ["numerics/linalg.py", "numerics/lqr.py", "numerics/lambdify.py",
                  "control/stand.py", "control/lqr.py", "control/linear.py",
                  "full/linearize.py"]
_NP_FORBIDDEN = {"dot", "matmul", "einsum", "inner", "tensordot", "vdot", "sum", "prod",
                 "mean", "linalg", "sin", "cos", "tan", "exp", "log", "tanh", "arctan2",
                 "arctan", "power", "hypot"}
_MATH_FORBIDDEN = {"sin", "cos", "tan", "exp", "log", "atan2", "atan", "tanh", "pow", "hypot"}


def design_violations(source: str, where: str) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(source)):
        at = f"{where}:{getattr(node, 'lineno', '?')}"
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.MatMult):
            out.append(f"{at}: @")
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            mod, attr = node.value.id, node.attr
            if mod in ("np", "numpy") and attr in _NP_FORBIDDEN:
                out.append(f"{at}: np.{attr}")
            if mod == "math" and attr in _MATH_FORBIDDEN:
                out.append(f"{at}: math.{attr}")
            if mod == "control" and attr in ("lqr", "care", "lyap"):
                out.append(f"{at}: control.{attr}")
        if isinstance(node, ast.ImportFrom) and node.module and (
                node.module.startswith("scipy.linalg") or node.module == "numpy.linalg"):
            out.append(f"{at}: from {node.module}")
    return out


#: functions that only report (eigenvalues for a person to read), never feed a simulation
DIAGNOSTICS = {("control/stand.py", "closed_loop_eigenvalues")}


def _without_diagnostics(rel: str) -> str:
    tree = ast.parse((SRC / rel).read_text())
    tree.body = [n for n in tree.body if not (isinstance(n, ast.FunctionDef)
                                              and (rel, n.name) in DIAGNOSTICS)]
    return ast.unparse(tree)


def test_no_library_linear_algebra_in_the_designs():
    bad = [v for rel in DESIGN_MODULES
           for v in design_violations(_without_diagnostics(rel), rel)]
    assert not bad, "\n".join(bad)


def test_the_design_scan_sees_each_form():
    src = ("import math\nfrom scipy.linalg import solve\n"
           "def f(a, b):\n    return a @ b + np.linalg.solve(a, b) + np.sum(a) + math.sin(a)"
           " + control.lqr(a, b) + np.dot(a, b)\n")
    kinds = [v.split(": ", 1)[1] for v in design_violations(src, "probe")]
    assert {"@", "np.linalg", "np.sum", "math.sin", "control.lqr", "np.dot",
            "from scipy.linalg"} <= set(kinds)


def test_a_model_no_input_reaches_is_refused():
    with pytest.raises(LQRDesignError, match="nothing to control"):
        lqr(np.zeros((2, 2)), np.zeros((2, 1)), np.eye(2), np.eye(1))
