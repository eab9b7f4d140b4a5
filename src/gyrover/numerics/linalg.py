"""Small dense linear algebra in a fixed order of IEEE operations.

numpy's ``@``, ``np.linalg`` and ``np.sum`` hand the work to BLAS and LAPACK, whose
kernels (and so the order of the additions, and fused multiply-adds) depend on the CPU:
the same call gives other last bits on an AMD EPYC and on an Intel Xeon. The functions
here compute every entry as a sequence of single IEEE operations (element-wise numpy
``+ - * /``, ``sqrt``, ``abs``, comparisons) in an order written in the code, so their
bits are the same on every CPU. They are for the design-time algebra of the LQR gains
(matrices of order up to about 100), not for speed.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SingularMatrixError", "matmul", "solve", "solve_min_norm", "inv", "lyap",
           "cholesky_ok", "null_space", "norm_fro", "orthonormal_complement", "max_abs", "eye"]


class SingularMatrixError(ValueError):
    """A matrix that must be invertible has a zero pivot."""


def _arr(a, name: str = "matrix") -> np.ndarray:
    x = np.array(a, dtype=float)  # a copy: the functions below work in place
    if x.ndim != 2:
        raise ValueError(f"{name} must be 2-D, got shape {x.shape}")
    if not np.isfinite(x).all():
        raise ValueError(f"{name} has non-finite entries")
    return x


def eye(n: int) -> np.ndarray:
    """The identity of order n."""
    return np.eye(n)


def max_abs(a) -> float:
    """Largest absolute entry (exact: a maximum has no rounding)."""
    a = np.asarray(a, dtype=float)
    return float(np.abs(a).max()) if a.size else 0.0


def matmul(a, b) -> np.ndarray:
    """``a @ b`` with each entry summed over k = 0, 1, ... in that order."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[0]:
        raise ValueError(f"matmul: shapes {a.shape} and {b.shape} do not match")
    out = np.zeros((a.shape[0], b.shape[1]))
    for k in range(a.shape[1]):
        out += a[:, k:k + 1] * b[k:k + 1, :]  # one product and one sum per entry
    return out


def solve(a, b) -> np.ndarray:
    """x with ``a x = b``: Gaussian elimination with partial pivoting (the first row of
    largest |pivot|), then back substitution. ``b`` may be 1-D or 2-D.

    Raises :class:`SingularMatrixError` on a zero pivot.
    """
    a = _arr(a, "a")
    n = a.shape[0]
    if a.shape[1] != n:
        raise ValueError(f"solve: a must be square, got shape {a.shape}")
    b0 = np.asarray(b, dtype=float)
    vec = b0.ndim == 1
    bb = _arr(b0.reshape(n, -1) if vec else b0, "b")
    if bb.shape[0] != n:
        raise ValueError(f"solve: b has {bb.shape[0]} rows, a has {n}")
    for k in range(n):
        p = k + int(np.argmax(np.abs(a[k:, k])))
        if a[p, k] == 0.0:
            raise SingularMatrixError(f"singular matrix (pivot {k} of {n} is zero)")
        if p != k:
            a[[k, p]] = a[[p, k]]
            bb[[k, p]] = bb[[p, k]]
        f = a[k + 1:, k] / a[k, k]
        a[k + 1:, k:] -= f[:, None] * a[k, k:]
        bb[k + 1:] -= f[:, None] * bb[k]
    x = np.zeros_like(bb)
    for k in range(n - 1, -1, -1):
        x[k] = bb[k] / a[k, k]
        bb[:k] -= a[:k, k:k + 1] * x[k]
    return x[:, 0] if vec else x


def inv(a) -> np.ndarray:
    """The inverse of a square matrix (:func:`solve` with the identity)."""
    a = np.asarray(a, dtype=float)
    return solve(a, np.eye(a.shape[0]))


def lyap(a, c) -> np.ndarray:
    """X with ``a X + X a^T + c = 0`` (python-control's ``lyap`` convention), from the
    Kronecker form ``(I (x) a + a (x) I) vec X = -vec c`` solved by :func:`solve`, and
    symmetrised when ``c`` is symmetric. Unique when no two eigenvalues of ``a`` sum to
    zero; otherwise :class:`SingularMatrixError` (or an ill-conditioned solve)."""
    a, c = _arr(a, "a"), _arr(c, "c")
    n = a.shape[0]
    eye_n = np.eye(n)
    big = np.kron(eye_n, a) + np.kron(a, eye_n)  # products of one entry each: exact order
    x = solve(big, -c.reshape(-1, order="F")).reshape(n, n, order="F")
    if np.array_equal(c, c.T):
        x = 0.5 * (x + x.T)
    return x


def cholesky_ok(a) -> bool:
    """True if the symmetric matrix ``a`` is positive definite (a Cholesky factorisation
    with every pivot > 0)."""
    a = _arr(a, "a")
    n = a.shape[0]
    for k in range(n):
        d = a[k, k]
        if not d > 0.0:
            return False
        r = np.sqrt(d)
        col = a[k + 1:, k] / r
        a[k + 1:, k + 1:] -= col[:, None] * col[None, :]
    return True


def _gauss_jordan(aug: np.ndarray, cols: int, rtol: float) -> tuple[list[int], int]:
    """Gauss-Jordan elimination in place with complete pivoting over the first ``cols``
    columns (the first largest |pivot|, row-major), until a pivot is below ``rtol`` times
    the largest entry of those columns: (column permutation, rank)."""
    rows = aug.shape[0]
    perm = list(range(cols))
    scale = max_abs(aug[:, :cols])
    rank = 0
    for k in range(min(rows, cols)):
        sub = np.abs(aug[k:, k:cols])
        i, j = divmod(int(np.argmax(sub)), sub.shape[1])
        if scale == 0.0 or sub[i, j] <= rtol * scale:
            break
        i, j = i + k, j + k
        aug[[k, i]] = aug[[i, k]]
        aug[:, [k, j]] = aug[:, [j, k]]
        perm[k], perm[j] = perm[j], perm[k]
        aug[k] = aug[k] / aug[k, k]
        others = [r for r in range(rows) if r != k]
        aug[others] -= aug[others, k:k + 1] * aug[k]
        rank = k + 1
    return perm, rank


def null_space(m, rtol: float = 1e-10) -> np.ndarray:
    """Basis (columns) of the null space of ``m``: Gauss-Jordan elimination with complete
    pivoting; a pivot below ``rtol`` times the largest entry of ``m`` ends it (the rank).

    Returns an array of shape (m.shape[1], nullity), each column scaled to unit length.
    """
    a = _arr(m, "m")
    cols = a.shape[1]
    perm, rank = _gauss_jordan(a, cols, rtol)
    basis = np.zeros((cols, cols - rank))
    for f in range(rank, cols):
        v = np.zeros(cols)
        v[perm[f]] = 1.0
        for p in range(rank):
            v[perm[p]] = -a[p, f]
        basis[:, f - rank] = v / norm_fro(v)
    return basis


def solve_min_norm(a, b, rtol: float = 1e-10) -> np.ndarray:
    """The least-norm x with ``a x = b`` (1-D b) for a rank-deficient ``a`` whose system is
    consistent: a basic solution by Gauss-Jordan elimination with complete pivoting (the
    columns with no pivot above ``rtol`` times the largest entry set to 0), minus its
    component in the null space of ``a``. Raises :class:`SingularMatrixError` if
    ``a x = b`` has no solution (to ``1e-9`` relative)."""
    a0 = _arr(a, "a")
    b0 = np.array(b, dtype=float).reshape(-1)
    cols = a0.shape[1]
    aug = np.hstack([a0, b0[:, None]])
    perm, rank = _gauss_jordan(aug, cols, rtol)
    x = np.zeros(cols)
    for p in range(rank):
        x[perm[p]] = aug[p, cols]
    resid = b0 - matmul(a0, x[:, None])[:, 0]
    if max_abs(resid) > 1e-9 * max(max_abs(b0), max_abs(a0) * max_abs(x), 1e-300):
        raise SingularMatrixError("a x = b has no solution (a is singular and b is not in "
                                  "its range)")
    n = null_space(a0, rtol)
    if n.shape[1]:
        u, _ = orthonormal_complement(n)
        x = x - matmul(u, matmul(u.T.copy(), x[:, None]))[:, 0]
    return x


def norm_fro(a) -> float:
    """The Frobenius (or Euclidean) norm, its squares summed in index order."""
    s = 0.0
    for x in np.asarray(a, dtype=float).ravel():
        s += float(x) * float(x)
    return float(np.sqrt(s))


def _dot(u: np.ndarray, v: np.ndarray) -> float:
    s = 0.0
    for x, y in zip(u, v, strict=True):
        s += float(x) * float(y)
    return s


def orthonormal_complement(w) -> tuple[np.ndarray, np.ndarray]:
    """(U, T): U an orthonormal basis of the columns of ``w`` (n x k), T one of their
    orthogonal complement (n x (n - rank)). Modified Gram-Schmidt, twice, over the columns
    of w and then the unit vectors e_0, e_1, ... in that order (an e_i that is almost in
    the span already is skipped)."""
    w = np.asarray(w, dtype=float)
    n = w.shape[0]
    basis: list[np.ndarray] = []

    def add(v: np.ndarray) -> bool:
        v = v.copy()
        n0 = norm_fro(v)
        for _ in range(2):
            for q in basis:
                v = v - _dot(q, v) * q
        nv = norm_fro(v)
        if nv <= 1e-8 * max(n0, 1e-300):
            return False
        basis.append(v / nv)
        return True

    for j in range(w.shape[1]):
        add(w[:, j])
    k = len(basis)
    for i in range(n):
        if len(basis) == n:
            break
        add(np.eye(n)[:, i])
    u = np.column_stack(basis[:k]) if k else np.zeros((n, 0))
    t = np.column_stack(basis[k:]) if len(basis) > k else np.zeros((n, 0))
    return u, t
