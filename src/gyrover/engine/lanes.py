"""The SIMD lane drivers: blocks of runs advance together, one lane per run.

Used when the controller and the robot both declare ``lanes = True`` (:func:`lanes_cover`;
today every balance, position, line and route law but LQR, on the ideal robots and on
the hardware robots of :func:`gyrover.hardware.build_robot`). Two drivers:

* the **generic lane driver** (:func:`generic_lane_engine`): the loop's own stage kernels
  (the parts of :attr:`gyrover.engine.loop.Loop.sample` and ``period``, then ``record``
  and ``finish``, in the order of ``rollout``), each called in a lane loop of its own on
  views (:func:`lane_vec`, :func:`lane_mat`: strided, no meminfo) of a (quantity, lane)
  workspace, compiled with every shape a constant, without the reference-counting
  runtime, and with :data:`gyrover.engine.entry.LANE_LLVM_OPTIONS` (no runtime
  unrolling, a high inlining threshold), so that each lane loop is an innermost loop of
  straight-line code and LLVM vectorises it (8 runs per zmm instruction on AVX-512);
  goal distances, robot outputs and end checks included. Its results equal the per-run
  driver's bit for bit (tests/test_engine_lanes.py): the same kernels, the same
  operations in the same order for each run. The noise draws of the sensors
  (:func:`gyrover.hardware.kernels.noise_when_k`) are computed in every lane and the
  unneeded ones discarded by a select once vectorised (the per-run driver skips them;
  the kept draws are the same bits).
* the **Prop. 1 block** (controllers declaring ``extra["lane_block"] = "prop1"`` on a
  robot declaring ``lane_block = "ideal_torque"``, without a goal distance:
  :func:`prop1_lanes_cover`), hand-specialised as below, kept because it is faster than
  the generic driver on that law (docs/performance.md).

Prop. 1 block: a block's state, parameters, gains and held command live in one
workspace ``W`` laid out row-major as (quantity, lane), so that every lane loop reads
and writes unit-stride rows at offsets LLVM can prove disjoint. Each lane loop calls
the scalar kernels of the law (:func:`~gyrover.control.balance.balance_torques_s_k`) and the plant
(:func:`~gyrover.model.torque_rates_s_k`, stepped by :func:`rk4_torque`, the classical
RK4 of :data:`gyrover.engine.rk4.RK4` with the state held in registers); compiled with
the raised inlining threshold, they inline and the loop body becomes straight-line
SIMD code (the polynomial sin/cos of ``sincos_k`` needs no library call). A finished
run is masked, not branched on, until its lane takes the range's next run.

In both drivers each lane has its own sample index: the runs of one call's range of
blocks are a queue, and a lane whose run has ended (a fall, a goal, the duration) takes
the next one at its sample 0, so that lanes do not compute ended runs while runs wait
(balance/paper with realism=paper, where about half the runs fall: 276 -> 161 CPU ns per
step taken, docs/performance.md). A run's operations do not depend on its lane or on
when it starts, so the results do not either.

:func:`lane_step_engine` is the same for one control period under actions given from
outside (:class:`gyrover.engine.step.BatchStep` on a robot declaring ``lanes``): the
plant step of :mod:`gyrover.engine.loop` on the ideal torque robot (no hold, no
disturbance: RK4 sub-steps and the end check), observed exactly.

The sequence per control period and the end codes are those of
:mod:`gyrover.engine.loop` (the end check is its :func:`~gyrover.engine.loop.end_code_k`),
and the results equal the per-run driver's bit for bit (tests/test_engine_lanes.py).
"""

from __future__ import annotations

import hashlib
import threading

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from .._jit import kernel
from ..control.balance import C_S0, balance_torques_s_k
from ..control.balance import _init as balance_init
from ..model import N_STATE, UA, UG, torque_rates_s_k
from .cache import enable_cache, source_hash
from .entry import LANE_LLVM_OPTIONS, Engine
from .loop import Loop, bind_run, end_code_k, unique_names
from .ops import TR_STATE, TR_T, TR_UA, TR_UG, copy_k, held_k
from .spec import R_DURATION, R_NON_FINITE, BatchSpec

__all__ = ["LANES", "GENERIC_LANES", "lanes_cover", "prop1_lanes_cover", "lane_engine",
           "generic_lane_engine", "lane_step_engine", "rk4_torque", "lane_vec", "lane_mat"]

#: Lanes per block: 4 AVX2 doubles x a few registers' worth of runs (16 is slower, 64 no
#: faster on the 2-core development machine; on the AVX-512 Xeon 16, 32 and 64 are alike).
LANES = 32

#: LLVM options of the Prop. 1 lane engine: two vectors of lanes in flight per iteration
#: (the law and RK4 are long dependency chains). Xeon, AVX-512, one thread, CPU time,
#: five alternations: 22.1-25.6 ns per step (median 24.1) against 25.5-26.0 (median
#: 26.0) without. It does not change what each lane computes, so not a bit.
INTERLEAVE = (("-force-vector-interleave=2", "-force-vector-interleave=0"),)

# rows of the block workspace W (each row holds the block's L lanes); K_: each lane's
# sample index, a float (exact below 2^53) in W, so that the lane loops read it at an
# offset LLVM can prove disjoint from the rows they store
S_, SN_, PP_, PC_, G_, CS_, U_, AL_, RS_, TE_, ML_, K_, NW = (
    0, 8, 16, 21, 26, 29, 30, 32, 33, 34, 35, 36, 37)


def lanes_cover(spec: BatchSpec) -> bool:
    """Whether a lane driver runs ``spec``: the controller and the robot both declare
    ``lanes`` (their kernels have a lane form). Prop. 1 on the ideal torque robot without
    a goal distance runs in its hand-specialised block (:func:`prop1_lanes_cover`), every
    other declared pair in the generic lane driver (:func:`generic_lane_engine`)."""
    return bool(spec.controller.lanes and spec.robot.lanes)


def prop1_lanes_cover(spec: BatchSpec) -> bool:
    """Whether the hand-specialised Prop. 1 block runs ``spec``: :func:`lanes_cover`, the
    controller declares that block (``extra["lane_block"] == "prop1"``) and the robot
    its plant's (``lane_block == "ideal_torque"``), the shapes are those of Prop. 1, and
    no goal distance is monitored."""
    c, rb = spec.controller, spec.robot
    return bool(lanes_cover(spec) and c.extra.get("lane_block") == "prop1"
                and rb.lane_block == "ideal_torque"
                and spec.distance is None and rb.n_state == 8
                and not rb.output_names and not rb.end_reasons
                and spec.g.shape[1] == 3 and spec.pp.shape[1] == 5 and spec.pc.shape[1] == 5)


@kernel
def zeros64(n):
    """``n`` float64 zeros from a 64-byte boundary: a lane workspace whose rows of 8 or
    more lanes start at cache lines, so that no zmm load or store splits one (numba
    aligns its arrays to 32 bytes only; measured in docs/performance.md)."""
    w = np.zeros(n + 8)
    off = ((64 - w.ctypes.data % 64) % 64) // 8
    return w[off:off + n]


@kernel
def rk4_torque(m, R, Ix, Iz, g, x, y, a, b, c, ad, bd, gd, u1, u2, h):
    """One classical RK4 step (:data:`gyrover.engine.rk4.RK4`) of the ideal torque plant
    (:func:`~gyrover.model.torque_deriv_k`) under held torques, state in scalars: the
    operations of :func:`gyrover.engine.rk4.make_step`, in its order."""
    hh = 0.5 * h
    h6 = h / 6.0
    x1, y1, aa1, bb1, gg1 = torque_rates_s_k(m, R, Ix, Iz, g, a, b, ad, bd, gd, u1, u2)
    ad2 = ad + hh * aa1
    bd2 = bd + hh * bb1
    gd2 = gd + hh * gg1
    x2, y2, aa2, bb2, gg2 = torque_rates_s_k(m, R, Ix, Iz, g, a + hh * ad, b + hh * bd, ad2,
                                             bd2, gd2, u1, u2)
    ad3 = ad + hh * aa2
    bd3 = bd + hh * bb2
    gd3 = gd + hh * gg2
    x3, y3, aa3, bb3, gg3 = torque_rates_s_k(m, R, Ix, Iz, g, a + hh * ad2, b + hh * bd2,
                                             ad3, bd3, gd3, u1, u2)
    ad4 = ad + h * aa3
    bd4 = bd + h * bb3
    gd4 = gd + h * gg3
    x4, y4, aa4, bb4, gg4 = torque_rates_s_k(m, R, Ix, Iz, g, a + h * ad3, b + h * bd3, ad4,
                                             bd4, gd4, u1, u2)
    return (x + h6 * (x1 + 2.0 * x2 + 2.0 * x3 + x4),
            y + h6 * (y1 + 2.0 * y2 + 2.0 * y3 + y4),
            a + h6 * (ad + 2.0 * ad2 + 2.0 * ad3 + ad4),
            b + h6 * (bd + 2.0 * bd2 + 2.0 * bd3 + bd4),
            c + h6 * (gd + 2.0 * gd2 + 2.0 * gd3 + gd4),
            ad + h6 * (aa1 + 2.0 * aa2 + 2.0 * aa3 + aa4),
            bd + h6 * (bb1 + 2.0 * bb2 + 2.0 * bb3 + bb4),
            gd + h6 * (gg1 + 2.0 * gg2 + 2.0 * gg3 + gg4))


@kernel
def _record_lane(o_traj, r, i, t, W, off, stride, u0, u1):
    o_traj[r, i, TR_T] = t
    for j in range(N_STATE):
        o_traj[r, i, TR_STATE + j] = W[off + j * stride]
    o_traj[r, i, TR_UA] = u0
    o_traj[r, i, TR_UG] = u1


def _make_block(L: int):
    """The kernel advancing runs ``i_lo .. i_hi - 1`` through their whole rollouts in
    ``L`` lanes; a lane whose run has ended takes the range's next run (at its sample 0),
    as in the generic driver (:func:`_make_generic_block`)."""

    @kernel
    def load(l, i, W, NR, RUN, S0, PP, PC, G, REF, n_ctrl, Tc, cs):
        # run i into lane l at its sample 0 (a zero workspace, as the block's start)
        for j in range(NW):
            W[j * L + l] = 0.0
        for j in range(8):
            W[(S_ + j) * L + l] = S0[i, j]
        for j in range(5):
            W[(PP_ + j) * L + l] = PP[i, j]
            W[(PC_ + j) * L + l] = PC[i, j]
        for j in range(3):
            W[(G_ + j) * L + l] = G[i, j]
        balance_init(S0[i], PC[i], G[i], REF[i], cs)  # exact observation at t = 0
        W[CS_ * L + l] = cs[C_S0]
        W[AL_ * L + l] = 1.0
        W[RS_ * L + l] = R_DURATION
        W[TE_ * L + l] = n_ctrl * Tc
        NR[l] = 0
        RUN[l] = i

    @kernel
    def unload(l, W, NR, RUN, rec_every, o_final, o_reason, o_tend, o_maxlean, o_u, o_traj,
               o_nrec):
        # the end of lane l's run: the last monitor, its last record, the outputs
        i = RUN[l]
        t_end = W[TE_ * L + l]
        lean = abs(W[(S_ + 3) * L + l] - 0.5 * np.pi)
        ml = W[ML_ * L + l]
        if lean > ml:
            ml = lean
        if rec_every > 0:
            _record_lane(o_traj, NR[l], i, t_end, W, S_ * L + l, L, W[U_ * L + l],
                         W[(U_ + 1) * L + l])
            NR[l] += 1
        for j in range(8):
            o_final[i, j] = W[(S_ + j) * L + l]
        o_reason[i] = int(W[RS_ * L + l])
        o_tend[i] = t_end
        o_maxlean[i] = ml
        o_u[i, UA] = W[(U_ + UA) * L + l]
        o_u[i, UG] = W[(U_ + UG) * L + l]
        o_nrec[i] = NR[l]

    @kernel
    def block(i_lo, i_hi, S0, PP, PC, G, REF, n_ctrl, n_sub, h, Tc, beta_min, rec_every,
              o_final, o_reason, o_tend, o_maxlean, o_u, o_traj, o_nrec):
        W = zeros64(NW * L)
        NR = np.zeros(L, dtype=np.int64)
        RUN = np.zeros(L, dtype=np.int64)  # the run in each lane, -1: none (idle)
        cs = np.zeros(1)
        if i_lo >= i_hi:
            return
        for l in range(L):  # every lane idle, holding the range's first run (no NaN)
            load(l, i_lo, W, NR, RUN, S0, PP, PC, G, REF, n_ctrl, Tc, cs)
            RUN[l] = -1
            W[AL_ * L + l] = 0.0
        n_idle = L  # lanes without a run: inactive (AL_ 0), RUN -1
        nxt = i_lo
        n_done = L + 1  # the first pass fills the lanes
        half_pi = 0.5 * np.pi
        while True:
            if n_done > n_idle:
                # lanes whose run has ended report it and take the range's next runs
                # (a run without a control period, n_ctrl = 0, ends as it is loaded)
                for l in range(L):
                    while RUN[l] < 0 or W[AL_ * L + l] == 0.0 or W[K_ * L + l] >= n_ctrl:
                        if RUN[l] >= 0:
                            unload(l, W, NR, RUN, rec_every, o_final, o_reason, o_tend,
                                   o_maxlean, o_u, o_traj, o_nrec)
                            RUN[l] = -1
                            W[AL_ * L + l] = 0.0
                            n_idle += 1
                        if nxt >= i_hi:
                            break
                        load(l, nxt, W, NR, RUN, S0, PP, PC, G, REF, n_ctrl, Tc, cs)
                        nxt += 1
                        n_idle -= 1
            if n_idle == L:
                break
            # one control period of every lane, at its own sample (row K_)
            for l in range(L):  # sample: law, monitor, and the hold's first RK4 sub-step
                alive = W[AL_ * L + l] > 0.0
                x = W[S_ * L + l]
                y = W[(S_ + 1) * L + l]
                a = W[(S_ + 2) * L + l]
                b = W[(S_ + 3) * L + l]
                c = W[(S_ + 4) * L + l]
                ad = W[(S_ + 5) * L + l]
                bd = W[(S_ + 6) * L + l]
                gd = W[(S_ + 7) * L + l]
                u1, u2 = balance_torques_s_k(
                    W[PC_ * L + l], W[(PC_ + 1) * L + l], W[(PC_ + 2) * L + l],
                    W[(PC_ + 3) * L + l], W[(PC_ + 4) * L + l], b, ad, bd, gd,
                    W[G_ * L + l], W[(G_ + 1) * L + l], W[CS_ * L + l], W[(G_ + 2) * L + l])
                W[U_ * L + l] = u1 if alive else W[U_ * L + l]
                W[(U_ + 1) * L + l] = u2 if alive else W[(U_ + 1) * L + l]
                lean = abs(b - half_pi)
                ml = W[ML_ * L + l]
                W[ML_ * L + l] = lean if (alive and lean > ml) else ml
                # same inputs as the law's: LLVM computes sin/cos(beta) once for both
                sn = rk4_torque(W[PP_ * L + l], W[(PP_ + 1) * L + l], W[(PP_ + 2) * L + l],
                                W[(PP_ + 3) * L + l], W[(PP_ + 4) * L + l], x, y, a, b, c, ad,
                                bd, gd, u1, u2, h)
                for j in range(8):
                    W[(SN_ + j) * L + l] = sn[j]
            if rec_every > 0:
                for l in range(L):
                    k = np.int64(W[K_ * L + l])
                    if RUN[l] >= 0 and W[AL_ * L + l] > 0.0 and k % rec_every == 0:
                        _record_lane(o_traj, NR[l], RUN[l], k * Tc, W, S_ * L + l, L,
                                     W[U_ * L + l], W[(U_ + 1) * L + l])
                        NR[l] += 1
            for _ in range(n_sub - 1):
                for l in range(L):  # the hold's further RK4 sub-steps
                    sn = rk4_torque(W[PP_ * L + l], W[(PP_ + 1) * L + l],
                                    W[(PP_ + 2) * L + l], W[(PP_ + 3) * L + l],
                                    W[(PP_ + 4) * L + l], W[SN_ * L + l],
                                    W[(SN_ + 1) * L + l], W[(SN_ + 2) * L + l],
                                    W[(SN_ + 3) * L + l], W[(SN_ + 4) * L + l],
                                    W[(SN_ + 5) * L + l], W[(SN_ + 6) * L + l],
                                    W[(SN_ + 7) * L + l], W[U_ * L + l],
                                    W[(U_ + 1) * L + l], h)
                    for j in range(8):
                        W[(SN_ + j) * L + l] = sn[j]
            n_done = 0
            for l in range(L):  # end check: an ended run keeps its last valid state
                alive = W[AL_ * L + l] > 0.0
                fin = np.isfinite(W[SN_ * L + l])
                for j in range(1, 8):
                    fin = fin & np.isfinite(W[(SN_ + j) * L + l])
                code = end_code_k(fin, W[(SN_ + 3) * L + l], beta_min)
                keep = alive & (code == R_DURATION)
                ended = alive & (code != R_DURATION)
                for j in range(8):
                    W[(S_ + j) * L + l] = W[(SN_ + j) * L + l] if keep else W[(S_ + j) * L + l]
                W[RS_ * L + l] = code if ended else W[RS_ * L + l]
                W[TE_ * L + l] = W[K_ * L + l] * Tc + Tc if ended else W[TE_ * L + l]
                W[AL_ * L + l] = 1.0 if keep else 0.0
                kn = W[K_ * L + l] + 1.0
                W[K_ * L + l] = kn
                # lanes without a run going on (idle ones too): a vector reduction, so
                # that the pass above runs only after the periods where a run ended
                n_done += 1 if (not keep or kn >= n_ctrl) else 0

    return block


def _build() -> Engine:
    block = _make_block(LANES)
    one = _make_block(1)

    @njit(nogil=True, error_model="numpy")
    def blocks(b_lo, b_hi, S0, PP, PC, HP, G, REF, SEED, n_ctrl, n_sub, h, Tc, beta_min,
               tol, stop, rec_every, n_cs, n_em, o_final, o_reason, o_tend, o_maxlean,
               o_dmin, o_tgoal, o_u, o_traj, o_nrec, o_omin, o_omax):
        # o_omin, o_omax: the robot outputs' extremes (a lane robot declares none)
        # the blocks' runs are one range: ended lanes take its next runs
        i_hi = min(b_hi * LANES, S0.shape[0])
        if b_lo * LANES < i_hi:
            block(b_lo * LANES, i_hi, S0, PP, PC, G, REF, n_ctrl, n_sub, h, Tc, beta_min,
                  rec_every, o_final, o_reason, o_tend, o_maxlean, o_u, o_traj, o_nrec)

    @njit(nogil=True, error_model="numpy")
    def small(S0, PP, PC, HP, G, REF, SEED, n_ctrl, n_sub, h, Tc, beta_min, tol, stop,
              rec_every, n_cs, n_em, o_final, o_reason, o_tend, o_maxlean, o_dmin, o_tgoal,
              o_u, o_traj, o_nrec, o_omin, o_omax):
        # fewer runs than LANES (a single interactive run): one lane, the runs in turn
        one(0, S0.shape[0], S0, PP, PC, G, REF, n_ctrl, n_sub, h, Tc, beta_min, rec_every,
            o_final, o_reason, o_tend, o_maxlean, o_u, o_traj, o_nrec)

    key = source_hash()
    enable_cache(blocks, key, f"lanes{LANES}")
    enable_cache(small, key, "lanes1")
    return Engine(blocks, LANES, small, kind="lanes", llvm_options=INTERLEAVE)


_LOCK = threading.Lock()
_ENGINE: list[Engine] = []


def lane_engine() -> Engine:
    """The (one) lane engine, built on first use."""
    with _LOCK:
        if not _ENGINE:
            _ENGINE.append(_build())
        return _ENGINE[0]


def _make_step_block(L: int):
    """The kernel advancing block ``b`` of ``L`` runs by one control period of the ideal
    torque robot (the plant step of :func:`gyrover.engine.loop.bind_plant`)."""
    NS = 8
    SN, PPr, Ur = 0, 8, 13  # rows of the block workspace

    @kernel
    def step_block(b, S, U, PP, active, K, n_sub, h, beta_min, o_status, o_end, SH):
        n = S.shape[0]
        i0 = b * L
        nl = min(L, n - i0)
        W = zeros64(15 * L)
        for l in range(L):
            i = i0 + (l if l < nl else 0)  # padding lanes copy the first run, never stored
            for j in range(NS):
                W[(SN + j) * L + l] = S[i, j]
            for j in range(5):
                W[(PPr + j) * L + l] = PP[i, j]
            W[(Ur + UA) * L + l] = U[i, UA]
            W[(Ur + UG) * L + l] = U[i, UG]
        for _ in range(n_sub):
            for l in range(L):
                sn = rk4_torque(W[PPr * L + l], W[(PPr + 1) * L + l], W[(PPr + 2) * L + l],
                                W[(PPr + 3) * L + l], W[(PPr + 4) * L + l], W[SN * L + l],
                                W[(SN + 1) * L + l], W[(SN + 2) * L + l],
                                W[(SN + 3) * L + l], W[(SN + 4) * L + l],
                                W[(SN + 5) * L + l], W[(SN + 6) * L + l],
                                W[(SN + 7) * L + l], W[Ur * L + l], W[(Ur + 1) * L + l], h)
                for j in range(NS):
                    W[(SN + j) * L + l] = sn[j]
        for l in range(nl):
            i = i0 + l
            if not active[i]:
                continue
            fin = np.isfinite(W[SN * L + l])
            for j in range(1, NS):
                fin = fin & np.isfinite(W[(SN + j) * L + l])
            code = end_code_k(fin, W[(SN + 3) * L + l], beta_min)
            o_status[i] = code
            K[i] += 1
            for j in range(NS):
                o_end[i, j] = W[(SN + j) * L + l]
            if code == R_DURATION:
                for j in range(NS):
                    S[i, j] = o_end[i, j]
            if code != R_NON_FINITE:  # the exact observation (a fall: of its end state)
                for j in range(NS):
                    SH[i, j] = o_end[i, j]

    return step_block


def _build_step() -> Engine:
    block = _make_step_block(LANES)
    one = _make_step_block(1)

    # error_model="numpy": a division by zero gives inf (then the end check's
    # non_finite), as in every other engine; Python's model raises instead, and the
    # branch it needs in each division keeps LLVM from vectorising the lane loops
    @njit(nogil=True, error_model="numpy")
    def blocks(b_lo, b_hi, S, U, PP, active, K, n_sub, h, beta_min, o_status, o_end, SH):
        for b in range(b_lo, b_hi):
            block(b, S, U, PP, active, K, n_sub, h, beta_min, o_status, o_end, SH)

    @njit(nogil=True, error_model="numpy")
    def small(b_lo, b_hi, S, U, PP, active, K, n_sub, h, beta_min, o_status, o_end, SH):
        for b in range(b_lo, b_hi):  # one run per block: fewer runs than LANES
            one(b, S, U, PP, active, K, n_sub, h, beta_min, o_status, o_end, SH)

    key = source_hash()
    enable_cache(blocks, key, f"step_lanes{LANES}")
    enable_cache(small, key, "step_lanes1")
    return Engine(blocks, LANES, small, kind="lanes")


_STEP_ENGINE: list[Engine] = []


def lane_step_engine() -> Engine:
    """The (one) lane engine of :class:`gyrover.engine.step.BatchStep`, built on first
    use: ``fn(b_lo, b_hi, S, U, PP, active, K, n_sub, h, beta_min, o_status, o_end,
    SH)`` over blocks of :data:`LANES` runs, ``small`` (same arguments) over blocks of
    one run."""
    with _LOCK:
        if not _STEP_ENGINE:
            _STEP_ENGINE.append(_build_step())
        return _STEP_ENGINE[0]


# ----------------------------------------------------------------- the generic driver
#: Lanes per block of the generic lane driver.
GENERIC_LANES = 16


@intrinsic
def _lane_vec(typingctx, arr, offset, n, stride):
    """The 1-D view ``arr[offset], arr[offset + stride], ...`` (``n`` float64) of a 1-D
    float64 array, without a meminfo (no reference counting: LLVM sees plain loads and
    stores at constant strides once the block is inlined)."""
    aty = types.Array(types.float64, 1, "A")
    sig = aty(arr, types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        a = context.make_array(signature.args[0])(context, builder, args[0])
        out = context.make_array(aty)(context, builder)
        isz = context.get_constant(types.intp, 8)
        context.populate_array(out, data=builder.gep(a.data, [args[1]]),
                               shape=cgutils.pack_array(builder, [args[2]]),
                               strides=cgutils.pack_array(builder, [builder.mul(args[3], isz)]),
                               itemsize=isz, meminfo=None)
        return out._getvalue()

    return sig, codegen


@intrinsic
def _lane_mat(typingctx, arr, offset, n0, n1, stride):
    """The 2-D view (``n0`` x ``n1``) of rows ``offset + (i n1 + j) stride`` of a 1-D
    float64 array, without a meminfo (as :func:`_lane_vec`)."""
    aty = types.Array(types.float64, 2, "A")
    sig = aty(arr, types.intp, types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        a = context.make_array(signature.args[0])(context, builder, args[0])
        out = context.make_array(aty)(context, builder)
        isz = context.get_constant(types.intp, 8)
        st = builder.mul(args[4], isz)
        context.populate_array(out, data=builder.gep(a.data, [args[1]]),
                               shape=cgutils.pack_array(builder, [args[2], args[3]]),
                               strides=cgutils.pack_array(builder, [builder.mul(st, args[3]),
                                                                    st]),
                               itemsize=isz, meminfo=None)
        return out._getvalue()

    return sig, codegen


@kernel
def lane_vec(arr, offset, n, stride):
    """The 1-D view ``arr[offset], arr[offset + stride], ...`` (``n`` float64) of a 1-D
    float64 array, without a meminfo (:func:`_lane_vec`). A module-level kernel, so that
    the lane engines' closures pickle by reference: numba keys its on-disk cache by the
    pickled closure, and an intrinsic pickles with a random per-process uuid."""
    return _lane_vec(arr, offset, n, stride)


@kernel
def lane_mat(arr, offset, n0, n1, stride):
    """The 2-D view (``n0`` x ``n1``) of rows ``offset + (i n1 + j) stride`` of a 1-D
    float64 array, without a meminfo (:func:`_lane_mat`; module level as
    :func:`lane_vec`)."""
    return _lane_mat(arr, offset, n0, n1, stride)


@kernel
def _to_rows(W, row, L, lane, A, i, n):
    """Run ``i``'s ``n`` entries of ``A`` into rows ``row ..`` of the block workspace, at
    ``lane``."""
    for j in range(n):
        W[(row + j) * L + lane] = A[i, j]


def _make_generic_block(loop: Loop, L: int, dims: tuple):
    """The engine's entry ``blocks(b_lo, b_hi, ...)``: the runs of blocks ``b_lo ..
    b_hi - 1`` (``L`` runs each, at most N) through their whole rollouts in ``L`` lanes,
    by the loop's stage kernels (:attr:`Loop.sample`, :attr:`Loop.record`,
    :attr:`Loop.period`, :attr:`Loop.finish`: the sequence of :attr:`Loop.rollout`), each
    called once per lane on the lane's views of the block workspace ``W``. The entry
    allocates it and calls the lanes' kernel, and nothing lies between them (numba
    re-optimises all the code inlined into each level of compiled calls: a level more
    cost about 2 s of a cold compile, docs/performance.md).

    Each lane runs one run at a time at its own sample index; a lane whose run has ended
    (a fall, the goal, the duration) is refilled with the next run of the range at its
    sample 0, so that a range in which runs end early does not compute ended runs until
    its last run ends (lanes idle only when the range has no run left). A run's
    operations do not depend on its lane or on when it starts: the same bits as the
    per-run driver whatever the order (tests/test_engine_lanes.py).

    ``dims`` (state, parameter, gain, reference, memory, estimator and output lengths)
    are compile-time constants, so that the kernels' loops over components unroll and
    each loop over the lanes is an innermost loop. The views carry no meminfo, so the
    reference counting numba emits for them folds away once inlined and no call is left
    in the lane loops: LLVM vectorises them (with :data:`LANE_LLVM_OPTIONS`). The entry is
    a closure over kernels and numbers only, so that it pickles the same in every process
    and numba's on-disk cache finds it (tests/test_engine_lanes.py).
    """
    record, finish = loop.record, loop.finish
    sample_copy, observe, control, hold = (loop.sample_copy, loop.observe, loop.control,
                                           loop.hold)
    sample_commit, sample_end = loop.sample_commit, loop.sample_end
    rk_step, period_end = loop.rk_step, loop.period_end
    ns, npp, npc, nhp, ng, nref, n_cs, n_em, n_o = dims
    n_st = loop.stages
    # rows of the block workspace W (quantity, lane): each row holds the L lanes
    r_s = 0
    r_s2 = r_s + ns
    r_sn = r_s2 + ns
    r_tmp = r_sn + ns
    r_K = r_tmp + ns
    r_pp = r_K + n_st * ns
    r_pc = r_pp + npp
    r_hp = r_pc + npc
    r_g = r_hp + nhp
    r_ref = r_g + ng
    r_cs = r_ref + nref
    r_cs2 = r_cs + n_cs
    r_em = r_cs2 + n_cs
    r_em2 = r_em + n_em
    r_sh = r_em2 + n_em
    r_u = r_sh + 8
    r_u2 = r_u + 2
    r_out = r_u2 + 2
    r_omin = r_out + n_o
    r_omax = r_omin + n_o
    # the per-run loop's scalars: active (1.0 / 0.0), reason code, t_end, the monitors
    r_act = r_omax + n_o
    r_rs = r_act + 1
    r_te = r_rs + 1
    r_ml = r_te + 1
    r_dm = r_ml + 1
    r_tg = r_dm + 1
    # each lane's sample index k, as a float (exact below 2^53) in W: a lane loop that
    # read it from an array of its own would need run-time alias checks against W's
    # rows (too many: the loop is not vectorised)
    r_k = r_tg + 1
    n_rows = r_k + 1

    @kernel
    def load(l, i, W, SD, NR, RUN, S0, PP, PC, HP, G, REF, SEED, n_ctrl, Tc):
        # run i into lane l at its sample 0, from a zero workspace as in the per-run
        # driver (the lane's rows may hold the run it had before)
        for j in range(n_rows):
            W[j * L + l] = 0.0
        _to_rows(W, r_s, L, l, S0, i, ns)
        _to_rows(W, r_pp, L, l, PP, i, npp)
        _to_rows(W, r_pc, L, l, PC, i, npc)
        _to_rows(W, r_hp, L, l, HP, i, nhp)
        _to_rows(W, r_g, L, l, G, i, ng)
        _to_rows(W, r_ref, L, l, REF, i, nref)
        for j in range(n_o):
            W[(r_omin + j) * L + l] = np.inf
            W[(r_omax + j) * L + l] = -np.inf
        SD[l] = SEED[i]
        NR[l] = 0
        RUN[l] = i
        W[r_act * L + l] = 1.0
        W[r_rs * L + l] = 0.0
        W[r_te * L + l] = n_ctrl * Tc
        W[r_ml * L + l] = 0.0
        W[r_dm * L + l] = np.nan
        W[r_tg * L + l] = np.nan

    @kernel
    def unload(l, W, NR, RUN, tol, rec_every, o_final, o_reason, o_tend, o_maxlean, o_dmin,
               o_tgoal, o_u, o_traj, o_nrec, o_omin, o_omax):
        # the end of lane l's run: the loop's finish, its last record, the outputs
        i = RUN[l]
        s = lane_vec(W, r_s * L + l, ns, L)
        u = lane_vec(W, r_u * L + l, 2, L)
        out = lane_vec(W, r_out * L + l, n_o, L)
        omin = lane_vec(W, r_omin * L + l, n_o, L)
        omax = lane_vec(W, r_omax * L + l, n_o, L)
        t_end = W[r_te * L + l]
        ml, dm, tg = finish(s, lane_vec(W, r_pp * L + l, npp, L),
                            lane_vec(W, r_hp * L + l, nhp, L), u,
                            lane_vec(W, r_ref * L + l, nref, L),
                            lane_vec(W, r_tmp * L + l, ns, L), out, omin, omax, tol, t_end,
                            W[r_ml * L + l], W[r_dm * L + l], W[r_tg * L + l])
        if rec_every > 0:
            NR[l] = record(o_traj, NR[l], i, True, t_end, s, u, out)
        for j in range(ns):
            o_final[i, j] = s[j]
        o_reason[i] = np.int64(W[r_rs * L + l])
        o_tend[i] = t_end
        o_maxlean[i] = ml
        o_dmin[i] = dm
        o_tgoal[i] = tg
        o_u[i, UA] = u[UA]
        o_u[i, UG] = u[UG]
        o_nrec[i] = NR[l]
        for j in range(n_o):
            o_omin[i, j] = omin[j]
            o_omax[i, j] = omax[j]

    @njit(nogil=True, error_model="numpy")
    def blocks(b_lo, b_hi, S0, PP, PC, HP, G, REF, SEED, n_ctrl, n_sub, h, Tc, beta_min,
               tol, stop, rec_every, _n_cs, _n_em, o_final, o_reason, o_tend, o_maxlean,
               o_dmin, o_tgoal, o_u, o_traj, o_nrec, o_omin, o_omax):
        # the runs of blocks b_lo .. b_hi - 1 are one range: ended lanes take its next
        # runs (_n_cs, _n_em: the engine's n_cs, n_em, constants here: its key)
        i_lo = b_lo * L
        i_hi = min(b_hi * L, S0.shape[0])
        if i_lo < i_hi:
            core(i_lo, i_hi, zeros64(n_rows * L), np.zeros(L, dtype=np.uint64),
                 np.zeros(L, dtype=np.int64), np.zeros(L, dtype=np.int64), S0, PP, PC, HP, G,
                 REF, SEED, n_ctrl, n_sub, h, Tc, beta_min, tol, stop, rec_every, o_final,
                 o_reason, o_tend, o_maxlean, o_dmin, o_tgoal, o_u, o_traj, o_nrec, o_omin,
                 o_omax)

    @kernel
    def core(i_lo, i_hi, W, SD, NR, RUN, S0, PP, PC, HP, G, REF, SEED, n_ctrl, n_sub, h, Tc,
             beta_min, tol, stop, rec_every, o_final, o_reason, o_tend, o_maxlean, o_dmin,
             o_tgoal, o_u, o_traj, o_nrec, o_omin, o_omax):
        # W: the lanes' workspace, SD their seeds, NR their trajectory rows, RUN the run
        # in each lane (-1: none, idle). A kernel of its own: written in the entry, the
        # lane loops kept the kernels as calls (not vectorised: 348 against 64 ns per
        # step, position/improved, benchmarks/lanes.py)
        for l in range(L):  # every lane idle, holding the range's first run (no NaN)
            load(l, i_lo, W, SD, NR, RUN, S0, PP, PC, HP, G, REF, SEED, n_ctrl, Tc)
            RUN[l] = -1
            W[r_act * L + l] = 0.0
        n_idle = L  # lanes without a run: inactive (r_act 0), RUN -1
        nxt = i_lo
        n_done = L + 1  # the first pass fills the lanes
        while True:
            if n_done > n_idle:
                # lanes whose run has ended report it and take the range's next runs
                # (a run without a control period, n_ctrl = 0, ends as it is loaded)
                for l in range(L):
                    while RUN[l] < 0 or W[r_act * L + l] == 0.0 or W[r_k * L + l] >= n_ctrl:
                        if RUN[l] >= 0:
                            unload(l, W, NR, RUN, tol, rec_every, o_final, o_reason, o_tend,
                                   o_maxlean, o_dmin, o_tgoal, o_u, o_traj, o_nrec, o_omin,
                                   o_omax)
                            RUN[l] = -1
                            W[r_act * L + l] = 0.0
                            n_idle += 1
                        if nxt >= i_hi:
                            break
                        load(l, nxt, W, SD, NR, RUN, S0, PP, PC, HP, G, REF, SEED, n_ctrl,
                             Tc)
                        nxt += 1
                        n_idle -= 1
            if n_idle == L:
                break
            # one control period of every lane, at its own sample k (row r_k; t = k Tc):
            # the sample's parts (sample_copy, observe, control, hold, sample_commit,
            # sample_end), the record, the period's parts (copy, n_sub RK sub-steps,
            # period_end), each in a lane loop of its own (an innermost loop LLVM can
            # vectorise)
            for l in range(L):
                sample_copy(lane_vec(W, r_s * L + l, ns, L), lane_vec(W, r_cs * L + l, n_cs, L),
                            lane_vec(W, r_em * L + l, n_em, L), lane_vec(W, r_u * L + l, 2, L),
                            lane_vec(W, r_s2 * L + l, ns, L),
                            lane_vec(W, r_cs2 * L + l, n_cs, L),
                            lane_vec(W, r_em2 * L + l, n_em, L),
                            lane_vec(W, r_u2 * L + l, 2, L))
            for l in range(L):
                kf = W[r_k * L + l]
                observe(kf * Tc, np.int64(kf), lane_vec(W, r_s2 * L + l, ns, L),
                        lane_vec(W, r_hp * L + l, nhp, L), SD[l],
                        lane_vec(W, r_em2 * L + l, n_em, L), lane_vec(W, r_sh * L + l, 8, L))
            starts = False
            for l in range(L):
                starts = starts | (W[r_k * L + l] == 0.0)
            if starts:  # some lane at its sample 0: the law's init there
                for l in range(L):
                    kf = W[r_k * L + l]
                    control(kf * Tc, kf == 0.0, lane_vec(W, r_sh * L + l, 8, L),
                            lane_vec(W, r_pc * L + l, npc, L), lane_vec(W, r_g * L + l, ng, L),
                            lane_vec(W, r_ref * L + l, nref, L),
                            lane_vec(W, r_cs2 * L + l, n_cs, L), lane_vec(W, r_u2 * L + l, 2, L))
            else:  # no init: a constant of this lane loop
                for l in range(L):
                    control(W[r_k * L + l] * Tc, False, lane_vec(W, r_sh * L + l, 8, L),
                            lane_vec(W, r_pc * L + l, npc, L), lane_vec(W, r_g * L + l, ng, L),
                            lane_vec(W, r_ref * L + l, nref, L),
                            lane_vec(W, r_cs2 * L + l, n_cs, L), lane_vec(W, r_u2 * L + l, 2, L))
            for l in range(L):
                hold(W[r_k * L + l] * Tc, lane_vec(W, r_s2 * L + l, ns, L),
                     lane_vec(W, r_u2 * L + l, 2, L), lane_vec(W, r_hp * L + l, nhp, L))
            for l in range(L):
                sample_commit(W[r_act * L + l] > 0.0, lane_vec(W, r_s * L + l, ns, L),
                              lane_vec(W, r_cs * L + l, n_cs, L),
                              lane_vec(W, r_em * L + l, n_em, L), lane_vec(W, r_u * L + l, 2, L),
                              lane_vec(W, r_s2 * L + l, ns, L),
                              lane_vec(W, r_cs2 * L + l, n_cs, L),
                              lane_vec(W, r_em2 * L + l, n_em, L),
                              lane_vec(W, r_u2 * L + l, 2, L))
            for l in range(L):
                was = W[r_act * L + l] > 0.0
                a, r, te, ml, dm, tg = sample_end(
                    W[r_k * L + l] * Tc, lane_vec(W, r_s * L + l, ns, L),
                    lane_vec(W, r_pp * L + l, npp, L), lane_vec(W, r_hp * L + l, nhp, L),
                    lane_vec(W, r_ref * L + l, nref, L), lane_vec(W, r_u * L + l, 2, L),
                    lane_vec(W, r_tmp * L + l, ns, L), lane_vec(W, r_out * L + l, n_o, L),
                    lane_vec(W, r_omin * L + l, n_o, L), lane_vec(W, r_omax * L + l, n_o, L),
                    tol, stop, was, np.int64(W[r_rs * L + l]), W[r_te * L + l],
                    W[r_ml * L + l], W[r_dm * L + l], W[r_tg * L + l])
                # an ended run has left the per-run loop: its monitors stay as they were
                W[r_act * L + l] = 1.0 if a else 0.0
                W[r_rs * L + l] = r
                W[r_te * L + l] = te
                W[r_ml * L + l] = ml if was else W[r_ml * L + l]
                W[r_dm * L + l] = dm if was else W[r_dm * L + l]
                W[r_tg * L + l] = tg if was else W[r_tg * L + l]
            if rec_every > 0:
                for l in range(L):
                    if RUN[l] >= 0 and np.int64(W[r_k * L + l]) % rec_every == 0:
                        NR[l] = record(o_traj, NR[l], RUN[l], W[r_act * L + l] > 0.0,
                                       W[r_k * L + l] * Tc, lane_vec(W, r_s * L + l, ns, L),
                                       lane_vec(W, r_u * L + l, 2, L),
                                       lane_vec(W, r_out * L + l, n_o, L))
            # a run that ended at the sample skips its period (the per-run loop leaves
            # then): for it, the period below changes nothing of what it reports
            for l in range(L):
                copy_k(lane_vec(W, r_sn * L + l, ns, L), lane_vec(W, r_s * L + l, ns, L))
            for _ in range(n_sub):
                for l in range(L):
                    rk_step(lane_vec(W, r_pp * L + l, npp, L), lane_vec(W, r_hp * L + l, nhp, L),
                            lane_vec(W, r_sn * L + l, ns, L),
                            held_k(lane_vec(W, r_u * L + l, 2, L)), h,
                            lane_mat(W, r_K * L + l, n_st, ns, L),
                            lane_vec(W, r_tmp * L + l, ns, L))
            for l in range(L):
                a, r, te = period_end(W[r_k * L + l] * Tc, lane_vec(W, r_s * L + l, ns, L),
                                      lane_vec(W, r_sn * L + l, ns, L),
                                      lane_vec(W, r_hp * L + l, nhp, L), Tc, beta_min,
                                      W[r_act * L + l] > 0.0, np.int64(W[r_rs * L + l]),
                                      W[r_te * L + l])
                W[r_act * L + l] = 1.0 if a else 0.0
                W[r_rs * L + l] = r
                W[r_te * L + l] = te
                W[r_k * L + l] += 1.0
            # lanes without a run going on (idle ones too): a vector reduction, so that
            # the pass above runs only after the periods where a run ended
            n_done = 0
            for l in range(L):
                n_done += 1 if (W[r_act * L + l] == 0.0 or W[r_k * L + l] >= n_ctrl) else 0

    return blocks


def _build_generic(loop: Loop, dims: tuple) -> tuple:
    blocks = _make_generic_block(loop, GENERIC_LANES, dims)
    one = _make_generic_block(loop, 1, dims)

    @njit(nogil=True, error_model="numpy")
    def small(S0, PP, PC, HP, G, REF, SEED, n_ctrl, n_sub, h, Tc, beta_min, tol, stop,
              rec_every, n_cs, n_em, o_final, o_reason, o_tend, o_maxlean, o_dmin, o_tgoal,
              o_u, o_traj, o_nrec, o_omin, o_omax):
        # fewer runs than a block: one lane, the runs one after another
        one(0, S0.shape[0], S0, PP, PC, HP, G, REF, SEED, n_ctrl, n_sub, h, Tc, beta_min,
            tol, stop, rec_every, n_cs, n_em, o_final, o_reason, o_tend, o_maxlean, o_dmin,
            o_tgoal, o_u, o_traj, o_nrec, o_omin, o_omax)

    return blocks, small, one


_GENERIC: dict[str, Engine] = {}


def _ref(fn) -> str:
    if "<locals>" in fn.__qualname__:
        raise ValueError(f"kernel {fn.__qualname__} must be defined at module level")
    return f"{fn.__module__}:{fn.__qualname__}"


def generic_lane_engine(spec: BatchSpec) -> Engine:
    """The generic lane driver for the kernels and shapes of ``spec`` (a controller and a
    robot that declare ``lanes``), built on first use: blocks of :data:`GENERIC_LANES`
    runs, each stage kernel of :func:`gyrover.engine.loop.bind_run` called lane by lane
    on views of a (quantity, lane) workspace, so that LLVM can run the lanes as SIMD
    code. The engine is specialised to the shapes of ``spec`` (state, parameter, gain,
    reference, memory, estimator, output lengths): they are part of its key."""
    c, rb = spec.controller, spec.robot
    kernels = (c.law, c.init, rb.deriv, rb.on_sample, rb.observe, rb.disturb, rb.outputs,
               rb.check) + ((spec.distance,) if spec.distance is not None else ())
    n_out = len(rb.output_names)
    dims = (spec.s0.shape[1], spec.pp.shape[1], spec.pc.shape[1], spec.hp.shape[1],
            spec.g.shape[1], spec.ref.shape[1], int(c.n_memory), int(rb.n_em),
            max(n_out, 1))
    ref = " ".join(map(_ref, kernels)) + " " + " ".join(map(str, dims))
    tag = hashlib.sha256(ref.encode()).hexdigest()[:16]
    with _LOCK:
        if tag not in _GENERIC:
            blocks, small, one = _build_generic(bind_run(c, rb, spec.distance), dims)
            unique_names((*kernels, *dims), blocks, small)
            unique_names((*kernels, *dims, "one lane"), one)  # not the blocks' name
            key = source_hash(kernels)
            enable_cache(blocks, key, f"glanes{GENERIC_LANES}_{tag}")
            enable_cache(small, key, f"glanes1_{tag}")
            _GENERIC[tag] = Engine(blocks, GENERIC_LANES, small, kind="lanes",
                                   llvm_options=LANE_LLVM_OPTIONS)
        return _GENERIC[tag]
