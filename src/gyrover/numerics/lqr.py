"""Continuous-time LQR designs whose gains have the same bits on every CPU, and that
check themselves.

:func:`lqr` minimises ``J = int x^T Q x + u^T R u dt`` for ``x' = A x + B u`` and returns
``K`` of ``u = -K x``, like ``control.lqr``, but

* **well posed first.** A *conserved quantity* of the model (a row vector ``w`` with
  ``w A = 0`` and ``w B = 0``: no input changes ``w x``, e.g. the vertical angular
  momentum of a robot whose torques are all internal) is an uncontrollable mode at
  eigenvalue 0, on the imaginary axis: no stabilising Riccati solution exists and a
  solver's answer depends on its rounding. :func:`lqr` finds such quantities
  (:func:`conserved_quantities`) and designs on their orthogonal complement (the
  invariant subspace ``w x = 0``, with the cost restricted to it), so ``K`` has no
  component that could act on them;
* **fixed-order arithmetic.** The Riccati equation is solved by the matrix sign
  function of the Hamiltonian (Roberts 1971, Byers 1987), polished by Newton-Kleinman
  steps (Kleinman 1968), each a Lyapunov equation solved in Kronecker form, all by
  :mod:`gyrover.numerics.linalg`: no BLAS or LAPACK, hence the same bits on every CPU;
* **checked.** The result must satisfy the Riccati equation to a relative residual of
  :data:`RESIDUAL_TOL`, be positive definite, and its closed loop on the design subspace
  must be stable with a Lyapunov certificate; otherwise :class:`LQRDesignError`, whose
  message says what is wrong (e.g. a mode that no input reaches).

The test suite compares the gains with ``control.lqr`` and ``scipy.linalg.
solve_continuous_are`` on well-posed problems (``tests/test_numerics.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .linalg import (
    SingularMatrixError,
    cholesky_ok,
    lyap,
    matmul,
    max_abs,
    norm_fro,
    null_space,
    orthonormal_complement,
    solve,
)

__all__ = ["LQRDesignError", "LQRResult", "lqr", "care", "conserved_quantities",
           "RESIDUAL_TOL", "CONSERVED_RTOL"]

#: Largest accepted relative residual of the Riccati equation (its terms' scale).
RESIDUAL_TOL = 1e-8
#: A row ``w`` with ``|w [A B]| <= CONSERVED_RTOL max|[A B]|`` is a conserved quantity.
CONSERVED_RTOL = 1e-10
_MAX_ITER = 200


class LQRDesignError(ValueError):
    """No stabilising LQR gain exists for the model, or the design failed its checks."""


@dataclass(frozen=True)
class LQRResult:
    """An LQR design: gain ``K`` (m x n) of ``u = -K x``, the Riccati solution ``X`` on the
    design subspace, the conserved quantities removed (rows of ``W``, k x n, unit length),
    the basis ``T`` (n x (n - k)) of the design subspace, the Newton iterations taken and
    the relative Riccati residual."""

    K: np.ndarray
    X: np.ndarray
    W: np.ndarray
    T: np.ndarray
    iterations: int
    residual: float


def _t(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=float).T)


def _check_inputs(A, B, Q, R) -> tuple[np.ndarray, ...]:
    A, B, Q, R = (np.array(x, dtype=float) for x in (A, B, Q, R))
    if B.ndim == 1:
        B = B[:, None]
    n, m = A.shape[0], B.shape[1]
    for name, x, shape in (("A", A, (n, n)), ("B", B, (n, m)), ("Q", Q, (n, n)),
                           ("R", R, (m, m))):
        if x.shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError(f"{name} has non-finite entries")
    if not (np.array_equal(Q, Q.T) and np.array_equal(R, R.T)):
        raise ValueError("Q and R must be symmetric")
    if not cholesky_ok(R):
        raise ValueError("R must be positive definite")
    return A, B, Q, R


def conserved_quantities(A, B, rtol: float = CONSERVED_RTOL) -> np.ndarray:
    """Rows ``w`` (unit length) with ``w A = 0`` and ``w B = 0`` to ``rtol``: quantities
    ``w x`` that no input changes (uncontrollable modes at eigenvalue 0)."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    ab = np.hstack([A, B if B.ndim == 2 else B[:, None]])
    return _t(null_space(_t(ab), rtol))


def _residual(A, B, Q, Rinv_Bt, X) -> float:
    At_X = matmul(_t(A), X)
    XG_X = matmul(matmul(X, B), matmul(Rinv_Bt, X))
    res = At_X + _t(At_X) - XG_X + Q
    scale = max(max_abs(At_X), max_abs(XG_X), max_abs(Q), 1e-300)
    return max_abs(res) / scale


def _sign_function(H: np.ndarray) -> np.ndarray:
    """sign(H) by Newton's iteration ``Z <- (c Z + (c Z)^-1) / 2`` with Frobenius-norm
    scaling ``c = sqrt(|Z^-1| / |Z|)`` (Byers 1987); quadratic once near sign(H)."""
    Z = H.copy()
    n = Z.shape[0]
    last = np.inf
    for _ in range(_MAX_ITER):
        try:
            Zi = solve(Z, np.eye(n))
        except SingularMatrixError:
            raise LQRDesignError("the Hamiltonian matrix has an eigenvalue on the imaginary "
                                 "axis (a mode on the axis that no input reaches)") from None
        c = float(np.sqrt(norm_fro(Zi) / norm_fro(Z)))
        Z_new = 0.5 * (c * Z + Zi / c)
        change = norm_fro(Z_new - Z) / norm_fro(Z_new)
        Z = Z_new
        if change <= 1e-13 or (change < 1e-8 and change >= last):
            return Z
        last = change
    raise LQRDesignError("the sign iteration of the Hamiltonian did not converge: an "
                         "eigenvalue on or near the imaginary axis")


def care(A, B, Q, R) -> tuple[np.ndarray, np.ndarray, int]:
    """Stabilising solution X of ``A^T X + X A - X B R^-1 B^T X + Q = 0`` and K =
    ``R^-1 B^T X``, for (A, B) stabilisable: (X, K, Newton iterations).

    A first X from the matrix sign function of the Hamiltonian ``H = [[A, -G], [-Q,
    -A^T]]`` (``G = B R^-1 B^T``): with ``S = sign(H)``, the stable invariant subspace
    ``[I; X]`` satisfies ``(S + I) [I; X] = 0``, solved for X in least squares (normal
    equations). Then Newton-Kleinman steps (each solves ``Ac^T X + X Ac + Q + K^T R K =
    0`` with ``Ac = A - B K`` and sets ``K = R^-1 B^T X``) polish it to the rounding
    floor: they stop when K stops changing (relative 1e-14) or when, below 1e-9, a step
    no longer reduces the change.
    """
    A, B, Q, R = _check_inputs(A, B, Q, R)
    n = A.shape[0]
    Rinv_Bt = solve(R, _t(B))
    G = matmul(B, Rinv_Bt)
    H = np.block([[A, -G], [-Q, -_t(A)]])
    S = _sign_function(H)
    lhs = np.vstack([S[:n, n:], S[n:, n:] + np.eye(n)])
    rhs = -np.vstack([S[:n, :n] + np.eye(n), S[n:, :n]])
    lt = _t(lhs)
    try:
        X = solve(matmul(lt, lhs), matmul(lt, rhs))
    except SingularMatrixError:
        raise LQRDesignError("the stable invariant subspace of the Hamiltonian is not a "
                             "graph: no stabilising solution (a mode no input reaches)") from None
    X = 0.5 * (X + _t(X))
    K = matmul(Rinv_Bt, X)
    last = np.inf
    for it in range(1, _MAX_ITER + 1):
        Ac = A - matmul(B, K)
        try:
            X = lyap(_t(Ac), Q + matmul(_t(K), matmul(R, K)))
        except SingularMatrixError:
            raise LQRDesignError("no stabilising gain: the closed loop of the Riccati "
                                 "iteration has a mode on the imaginary axis") from None
        K_new = matmul(Rinv_Bt, X)
        change = max_abs(K_new - K) / max(max_abs(K_new), 1e-300)
        K = K_new
        if change <= 1e-14 or (change < 1e-9 and change >= last):
            return X, K, it
        last = change
    raise LQRDesignError(f"the Newton iteration of the Riccati equation did not converge "
                         f"in {_MAX_ITER} steps (last relative change {last:.2g})")


def _projection(A: np.ndarray, W: np.ndarray, settle) -> np.ndarray:
    """I - X_e (W X_e)^-1 W: the projection onto ``W x = 0`` along the columns of X_e."""
    n, k = A.shape[0], W.shape[0]
    if k == 0:
        return np.eye(n)
    if isinstance(settle, str):
        if settle != "orthogonal":
            raise ValueError(f"settle: expected 'orthogonal' or directions, got {settle!r}")
        Xe = _t(W)
    elif settle is None:
        # the open-loop equilibria (A x = 0) along which the conserved quantities change
        # most; none: the orthogonal directions
        N = null_space(A, CONSERVED_RTOL)
        WN = matmul(W, N)
        Xe = matmul(N, _t(WN)) if N.shape[1] else _t(W)
        if not N.shape[1] or max_abs(WN) <= 1e-8 * max(max_abs(W), 1e-300):
            Xe = _t(W)
    else:
        Xe = np.array(settle, dtype=float).reshape(n, -1)
        if Xe.shape[1] != k:
            raise ValueError(f"settle must have {k} column(s), one per conserved quantity")
        if max_abs(matmul(A, Xe)) > 1e-9 * max(max_abs(A), 1.0) * max_abs(Xe):
            raise ValueError("settle must hold open-loop equilibria (A x_e = 0)")
    try:
        M = solve(matmul(W, Xe), W)
    except SingularMatrixError:
        if settle is None:  # the equilibria hold only some of the quantities
            return _projection(A, W, "orthogonal")
        raise ValueError("settle: the conserved quantities do not change along these "
                         "directions (W x_e is singular)") from None
    return np.eye(n) - matmul(Xe, M)


def lqr(A, B, Q, R, *, settle=None, what: str = "the model") -> LQRResult:
    """LQR gain of ``u = -K x`` (module docstring): conserved quantities removed, the
    Riccati equation solved in fixed-order arithmetic, the result checked.

    ``settle`` (n x k, or n for one) are open-loop equilibria (``A x_e = 0``) in which
    the conserved quantities end: a start with ``w x != 0`` cannot reach the origin, and
    the loop takes it to the equilibrium ``x_e (w x) / (w x_e)`` instead. ``K`` is the
    design subspace's gain composed with the projection along ``settle`` (``K x_e = 0``):
    the gain on the subspace ``w x = 0``, where the design is optimal, does not depend on
    it. Default (None): the equilibria of the model along which the conserved quantities
    change most (the null space of A projected on W), or, if none carries them,
    ``"orthogonal"``: the conserved quantities' own directions (``x_e = w^T``).
    ``what`` names the model in error messages (e.g. "the standstill model at
    flywheel_rate = 100").

    Raises
    ------
    LQRDesignError
        If no stabilising gain exists on the design subspace or the result fails a check.
    ValueError
        On malformed matrices (shapes, non-finite entries, R not positive definite).
    """
    A, B, Q, R = _check_inputs(A, B, Q, R)
    n = A.shape[0]
    W = conserved_quantities(A, B)
    if n - W.shape[0] == 0:
        raise LQRDesignError(f"{what}: no input changes any state; nothing to control")
    _, T = orthonormal_complement(_t(W))
    Tt = _t(T)
    Ar, Br, Qr = matmul(Tt, matmul(A, T)), matmul(Tt, B), matmul(Tt, matmul(Q, T))
    Qr = 0.5 * (Qr + _t(Qr))
    try:
        X, Kr, its = care(Ar, Br, Qr, R)
    except LQRDesignError as e:
        raise LQRDesignError(f"{what}: {e}") from None
    Rinv_Bt = solve(R, _t(Br))
    res = _residual(Ar, Br, Qr, Rinv_Bt, X)
    if not res <= RESIDUAL_TOL:
        raise LQRDesignError(f"{what}: the Riccati residual {res:.2g} exceeds "
                             f"{RESIDUAL_TOL:g}: the design is ill-conditioned")
    if not cholesky_ok(X):
        raise LQRDesignError(f"{what}: the Riccati solution is not positive definite")
    # closed-loop stability on the design subspace: Ac^T Y + Y Ac + I = 0 has Y > 0
    Ac = Ar - matmul(Br, Kr)
    try:
        Y = lyap(_t(Ac), np.eye(Ac.shape[0]))
        stable = cholesky_ok(Y)
    except SingularMatrixError:
        stable = False
    if not stable:
        raise LQRDesignError(f"{what}: the designed closed loop is not stable")
    K = matmul(matmul(Kr, Tt), _projection(A, W, settle))
    return LQRResult(K=K, X=X, W=W, T=T, iterations=its, residual=res)
