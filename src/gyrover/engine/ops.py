"""Batch-agnostic primitives of the closed loop (:mod:`gyrover.engine.loop`).

The loop is written once, for two shapes of its operands (as every kernel, see
:mod:`gyrover._jit`): component-first arrays over a batch (``s[3]`` is the lean of every
run; the numpy driver) or one run's vectors (``s[3]`` is a float; the compiled
drivers). Most operations read the same in both; the few that do not (an "any run
still running?", a per-run event mask, a trajectory row) are these functions: plain
numpy when called from Python, a scalar implementation (no allocation, no array) when
numba compiles them (``@overload`` on the type of the mask).
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import overload

from ..model import N_STATE, UA, UG

__all__ = ["TR_T", "TR_STATE", "TR_UA", "TR_UG", "TR_OUT",
           "any_k", "full_k", "held_k", "record_k", "record_out_k", "copy_k", "commit_k",
           "axpy_k", "combine_k", "extremes_k"]


def any_k(mask):
    """Whether any run is still set in ``mask`` (a bool, or a bool array over runs)."""
    return bool(np.any(mask))


@overload(any_k)
def _any_nb(mask):
    if isinstance(mask, types.Boolean):
        return lambda mask: mask
    return lambda mask: np.any(mask)


def full_k(like, value):
    """``value`` for every run: an array shaped as the per-run row ``like``, or a scalar."""
    return np.full(np.shape(like), value)


@overload(full_k)
def _full_nb(like, value):
    if isinstance(like, types.Number):
        return lambda like, value: value
    return lambda like, value: np.full(like.shape, value)


def held_k(u):
    """The held command ``u`` as the plant step reads it: ``u`` itself (numpy), or, for
    one run compiled, the tuple ``(u[UA], u[UG])``: values the compiler knows no store
    in the step changes, so what the RK stages compute from them alone (the velocity
    robot's feed-forward friction of eq. 29) is computed once per period."""
    return u


@overload(held_k)
def _held_nb(u):
    if isinstance(u, types.Array) and u.ndim == 1:
        return lambda u: (u[UA], u[UG])
    return lambda u: u


def copy_k(dst, src):
    """``dst[:] = src`` for component-first vectors (no allocation under numba)."""
    dst[...] = src


@overload(copy_k)
def _copy_nb(dst, src):
    def impl(dst, src):
        # a driver may alias them (a copy onto itself); no test for it, which keeps the
        # lane driver's loop over runs vectorisable
        for j in range(dst.shape[0]):
            dst[j] = src[j]

    return impl


def axpy_k(dst, x, a, y):
    """``dst = x + a * y`` for component-first vectors (``a`` a number)."""
    dst[...] = x + a * y


@overload(axpy_k)
def _axpy_nb(dst, x, a, y):
    def impl(dst, x, a, y):
        for j in range(dst.shape[0]):
            dst[j] = x[j] + a * y[j]

    return impl


def combine_k(s, hb, w, K):
    """``s = s + hb * (w[0] K[0] + w[1] K[1] + ...)``, summed left to right."""
    acc = w[0] * K[0]
    for i in range(1, w.shape[0]):
        acc = acc + w[i] * K[i]
    s[...] = s + hb * acc


@overload(combine_k)
def _combine_nb(s, hb, w, K):
    def impl(s, hb, w, K):
        for j in range(s.shape[0]):
            acc = w[0] * K[0, j]
            for i in range(1, w.shape[0]):
                acc = acc + w[i] * K[i, j]
            s[j] = s[j] + hb * acc

    return impl


def commit_k(mask, dst, src):
    """``dst <- src`` for the runs set in ``mask`` (finished runs keep their values)."""
    dst[:, mask] = src[:, mask]


@overload(commit_k)
def _commit_nb(mask, dst, src):
    def impl(mask, dst, src):
        if mask and dst.ctypes.data != src.ctypes.data:
            for j in range(dst.shape[0]):
                dst[j] = src[j]

    return impl


#: trajectory columns: t, the 8 model states, the held command (u1, u2), then the robot's
#: outputs
TR_T = 0
TR_STATE = 1
TR_UA = TR_STATE + N_STATE
TR_UG = TR_UA + 1
TR_OUT = TR_UG + 1


def record_k(traj, nrec, run, mask, t, s, u):
    """Append a trajectory row (t, the 8 model states, the held command) for every run in
    ``mask``; ``traj`` is (rows, runs, TR_OUT + outputs), ``nrec`` the rows each run has
    so far, ``run`` its index in ``traj``. Returns the new ``nrec``."""
    sel = np.flatnonzero(mask)
    rows, cols = nrec[sel], run[sel]
    traj[rows, cols, TR_T] = np.broadcast_to(t, mask.shape)[sel]
    for j in range(N_STATE):
        traj[rows, cols, TR_STATE + j] = s[j][sel]
    traj[rows, cols, TR_UA] = u[UA][sel]
    traj[rows, cols, TR_UG] = u[UG][sel]
    return nrec + mask


@overload(record_k)
def _record_nb(traj, nrec, run, mask, t, s, u):
    def impl(traj, nrec, run, mask, t, s, u):
        if not mask:
            return nrec
        traj[nrec, run, TR_T] = t
        for j in range(N_STATE):
            traj[nrec, run, TR_STATE + j] = s[j]
        traj[nrec, run, TR_UA] = u[UA]
        traj[nrec, run, TR_UG] = u[UG]
        return nrec + 1

    return impl


def record_out_k(traj, nrec, run, mask, out, n_out):
    """Write the robot's ``n_out`` outputs ``out`` into columns ``TR_OUT ..`` of the row
    :func:`record_k` is about to append (row ``nrec``) for every run in ``mask``."""
    sel = np.flatnonzero(mask)
    rows, cols = nrec[sel], run[sel]
    for j in range(n_out):
        traj[rows, cols, TR_OUT + j] = out[j][sel]


@overload(record_out_k)
def _record_out_nb(traj, nrec, run, mask, out, n_out):
    def impl(traj, nrec, run, mask, out, n_out):
        if mask:
            for j in range(n_out):
                traj[nrec, run, TR_OUT + j] = out[j]

    return impl


def extremes_k(out, omin, omax, n_out):
    """Fold the outputs ``out`` into their running extremes ``omin``, ``omax`` (in place;
    a NaN output leaves them as they are)."""
    for j in range(n_out):
        omin[j] = np.where(out[j] < omin[j], out[j], omin[j])
        omax[j] = np.where(out[j] > omax[j], out[j], omax[j])


@overload(extremes_k)
def _extremes_nb(out, omin, omax, n_out):
    def impl(out, omin, omax, n_out):
        for j in range(n_out):
            if out[j] < omin[j]:
                omin[j] = out[j]
            if out[j] > omax[j]:
                omax[j] = out[j]

    return impl
