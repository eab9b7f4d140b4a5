"""The compiled drivers: a batch of runs in one call, on all local cores.

:func:`per_run_engine` compiles :attr:`gyrover.engine.loop.Loop.rollout` once per
(controller, robot, goal distance) into an entry ``run_range(i_lo, i_hi, ...)`` that
runs runs ``i_lo .. i_hi - 1`` one after another, each in a private workspace;
:func:`run_entry` runs disjoint ranges on ``numba.get_num_threads()`` threads (the
compiled code releases the GIL; this compiles in half the time of a ``parallel=True``
``prange``). When the controller and the robot both declare ``lanes = True``, a SIMD
lane driver (:mod:`gyrover.engine.lanes`) is used instead (the generic one from a block
of runs on: :func:`compile_engine`); it gives the same bits.

Everything is compiled with a raised LLVM inlining threshold
(:data:`gyrover.engine.entry.LLVM_OPTIONS`).
"""

from __future__ import annotations

import hashlib
import threading
from collections.abc import Callable

import numpy as np
from numba import carray, njit, types
from numba.extending import intrinsic
from numba.np.unsafe.ndarray import to_fixed_tuple

from .cache import enable_cache, source_hash
from .entry import Engine, run_entry
from .lanes import (
    GENERIC_LANES,
    generic_lane_engine,
    lane_engine,
    lanes_cover,
    prop1_lanes_cover,
)
from .loop import bind_run, unique_names
from .spec import BatchResult, BatchSpec, batch_result

__all__ = ["rollout_compiled", "rollout_engine", "compile_engine", "per_run_engine"]

#: longest ``hp`` passed to the kernels as a tuple (the disk robots' 61 entries are); a
#: longer one (the full robot's 571) stays an array: a tuple read at an index known only
#: at run time (its gain schedule) compiles to a switch over every entry
HP_TUPLE_MAX = 64

_LOCK = threading.Lock()
_ENGINES: dict[tuple, Engine] = {}


@intrinsic
def _ptr(typingctx, arr, offset):
    """Pointer to ``arr[offset]`` (1-D float64 array), for meminfo-less ``carray`` views."""
    sig = types.CPointer(arr.dtype)(arr, offset)

    def codegen(context, builder, signature, args):
        a = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.gep(a.data, [args[1]])

    return sig, codegen


def _ref(fn: Callable) -> str:
    if "<locals>" in fn.__qualname__:
        raise ValueError(f"kernel {fn.__qualname__} must be defined at module level")
    return f"{fn.__module__}:{fn.__qualname__}"


def _kernels(spec: BatchSpec) -> tuple:
    c, rb = spec.controller, spec.robot
    return (c.law, c.init, rb.deriv, rb.on_sample, rb.observe, rb.disturb, rb.outputs,
            rb.check) + ((spec.distance,) if spec.distance is not None else ())


def per_run_engine(spec: BatchSpec) -> Engine:
    """The compiled per-run driver for the kernels of ``spec``."""
    kernels = _kernels(spec)
    n_hp = spec.hp.shape[1]
    tag = hashlib.sha256(" ".join(map(_ref, kernels)).encode()).hexdigest()[:16]
    tag += f"_{n_hp}" if n_hp <= HP_TUPLE_MAX else ""  # compiled for this length of hp
    key = ("per-run", tag)
    with _LOCK:
        if key in _ENGINES:
            return _ENGINES[key]
        loop = bind_run(spec.controller, spec.robot, spec.distance)
        eng = Engine(_build_per_run(loop.rollout, loop.stages,
                                    len(spec.robot.output_names), n_hp))
        unique_names(kernels, eng.fn)
        enable_cache(eng.fn, source_hash(kernels), "run_" + tag)
        _ENGINES[key] = eng
        return eng


def _build_per_run(rollout, n_stages: int, n_out: int, n_hp: int):
    n_o = max(n_out, 1)  # the outputs' workspaces (one unused entry when there are none)
    # a run's hp as a tuple of n_hp floats when n_hp <= HP_TUPLE_MAX, else the row
    # itself (numba prunes the branch not taken: both are constants here)
    hp_tuple = n_hp <= HP_TUPLE_MAX

    @njit(nogil=True, error_model="numpy")
    def run_range(i_lo, i_hi, S0, PP, PC, HP, G, REF, SEED, n_ctrl, n_sub, h, Tc, beta_min,
                  tol, stop, rec_every, n_cs, n_em, o_final, o_reason, o_tend, o_maxlean,
                  o_dmin, o_tgoal, o_u, o_traj, o_nrec, o_omin, o_omax):
        ns = S0.shape[1]
        npp = PP.shape[1]
        npc = PC.shape[1]
        nhp = HP.shape[1]
        ng = G.shape[1]
        nref = REF.shape[1]
        nw = (3 + n_stages) * ns + npp + npc + nhp + ng + nref + n_cs + n_em + 10 + 3 * n_o
        for i in range(i_lo, i_hi):
            # one private workspace per run; the kernels get views of it without a
            # meminfo (carray): no atomic reference counting, no shared cache lines
            W = np.zeros(nw)
            o = 0
            s = carray(_ptr(W, o), ns)
            o += ns
            sn = carray(_ptr(W, o), ns)
            o += ns
            tmp = carray(_ptr(W, o), ns)
            o += ns
            K = carray(_ptr(W, o), (n_stages, ns))
            o += n_stages * ns
            pp = carray(_ptr(W, o), npp)
            o += npp
            pc = carray(_ptr(W, o), npc)
            o += npc
            hp = carray(_ptr(W, o), nhp)
            o += nhp
            g = carray(_ptr(W, o), ng)
            o += ng
            ref = carray(_ptr(W, o), nref)
            o += nref
            cs = carray(_ptr(W, o), n_cs)
            o += n_cs
            em = carray(_ptr(W, o), n_em)
            o += n_em
            sh = carray(_ptr(W, o), 8)
            o += 8
            u = carray(_ptr(W, o), 2)
            o += 2
            out = carray(_ptr(W, o), n_o)
            o += n_o
            omin = carray(_ptr(W, o), n_o)
            o += n_o
            omax = carray(_ptr(W, o), n_o)
            for j in range(n_o):
                omin[j] = np.inf
                omax[j] = -np.inf
            for j in range(ns):
                s[j] = S0[i, j]
            for j in range(npp):
                pp[j] = PP[i, j]
            for j in range(npc):
                pc[j] = PC[i, j]
            for j in range(nhp):
                hp[j] = HP[i, j]
            for j in range(ng):
                g[j] = G[i, j]
            for j in range(nref):
                ref[j] = REF[i, j]
            # one run is active whenever its loop body runs (it stops when it ends), so
            # the sample's staging buffers are the state itself (s2 = s, ...)
            # the settings as values, not memory: the compiler then knows that no store
            # of the loop changes them (the workspace's views may alias, for all it
            # knows) and computes what depends on them alone once (the tilt of a slope,
            # with the held command the feed-forward friction of the RK stages)
            if hp_tuple:
                hpt = to_fixed_tuple(hp, n_hp)
            else:
                hpt = hp
            maxlean, dmin, tgoal, reason, t_end, nrec = rollout(
                i, s, pp, pc, hpt, g, ref, SEED[i], cs, em, sh, u, s, cs, em, u, sn, K, tmp,
                out, omin, omax, n_ctrl, n_sub, h, Tc, beta_min, tol, stop, rec_every, o_traj)
            for j in range(ns):
                o_final[i, j] = s[j]
            o_reason[i] = reason
            o_tend[i] = t_end
            o_maxlean[i] = maxlean
            o_dmin[i] = dmin
            o_tgoal[i] = tgoal
            o_u[i, 0] = u[0]
            o_u[i, 1] = u[1]
            o_nrec[i] = nrec
            for j in range(n_o):
                o_omin[i, j] = omin[j]
                o_omax[i, j] = omax[j]
            W[0] = 0.0  # used after the views: keeps W alive while they are

    return run_range


def compile_engine(spec: BatchSpec, lanes: bool | None = None) -> Engine:
    """The compiled engine for ``spec``: a lane driver when ``lanes`` (the controller and
    the robot must declare ``lanes = True``: Prop. 1 on the ideal torque robot without a
    goal distance runs in its own block, any other pair in the generic lane driver), else
    the per-run driver. Default (``None``): a lane driver wherever both declare ``lanes``
    (they declare it where it is measured faster than the per-run driver:
    docs/performance.md, benchmarks/lanes.py), except the generic one for fewer runs
    than a block (:data:`gyrover.engine.lanes.GENERIC_LANES`), which run one at a time
    in the per-run driver. Every choice gives the same bits."""
    if lanes is None:
        lanes = lanes_cover(spec) and (prop1_lanes_cover(spec)
                                       or spec.s0.shape[0] >= GENERIC_LANES)
    elif lanes and not lanes_cover(spec):
        raise ValueError("the lane driver does not cover this controller and robot")
    if not lanes:
        return per_run_engine(spec)
    return lane_engine() if prop1_lanes_cover(spec) else generic_lane_engine(spec)


def rollout_compiled(b: BatchSpec, lanes: bool | None = None) -> BatchResult:
    """Run a :class:`~gyrover.engine.spec.BatchSpec` with a compiled driver (see
    :func:`compile_engine` for ``lanes``)."""
    return rollout_engine(compile_engine(b, lanes), b)


def rollout_engine(eng: Engine, b: BatchSpec) -> BatchResult:
    """Run ``b`` with the compiled engine ``eng`` (one built for the kernels of ``b``:
    :func:`compile_engine`, or a driver chosen by hand, e.g. to compare two)."""
    n, ns = b.s0.shape
    o_final = np.zeros((n, ns))
    o_reason = np.zeros(n, dtype=np.int64)
    o_tend = np.zeros(n)
    o_maxlean = np.zeros(n)
    o_dmin = np.full(n, np.nan)
    o_tgoal = np.full(n, np.nan)
    o_u = np.zeros((n, 2))
    n_out = len(b.robot.output_names)
    n_rec = (b.n_ctrl // b.rec_every + 2) if b.rec_every else 1
    o_traj = np.full((n_rec, n if b.rec_every else 1, 11 + n_out), np.nan)
    o_nrec = np.zeros(n, dtype=np.int64)
    o_omin = np.full((n, max(n_out, 1)), np.inf)
    o_omax = np.full((n, max(n_out, 1)), -np.inf)
    with np.errstate(all="ignore"):
        # scalars cast, so that one compiled signature serves every call
        run_entry(eng, n, (b.s0, b.pp, b.pc, b.hp, b.g, b.ref, b.seed, int(b.n_ctrl),
                           int(b.n_sub), float(b.h), float(b.control_period),
                           float(b.beta_min), float(b.goal_tolerance), bool(b.stop_at_goal),
                           int(b.rec_every), int(b.controller.n_memory), int(b.robot.n_em),
                           o_final, o_reason, o_tend, o_maxlean, o_dmin, o_tgoal, o_u,
                           o_traj, o_nrec, o_omin, o_omax))
    return batch_result(o_final, o_reason, o_tend, o_maxlean, o_dmin, o_tgoal, o_u,
                        o_traj if b.rec_every else None, o_nrec, b.robot, o_omin, o_omax)
