"""The SIMD lane driver: blocks of :data:`LANES` runs advance together.

Used when the controller and the robot both declare ``lanes = True`` (today: Prop. 1,
``balance/paper``, on the ideal torque robot) and no goal distance is monitored. A
block's state, parameters, gains and held command live in one workspace ``W`` laid out
row-major as (quantity, lane), so that every lane loop reads and writes unit-stride rows
at offsets LLVM can prove disjoint. Each lane loop calls the scalar kernels of the law
(:func:`~gyrover.control.balance.balance_torques_s_k`) and the plant
(:func:`~gyrover.model.torque_rates_s_k`, stepped by :func:`rk4_torque`, the classical
RK4 of :data:`gyrover.engine.rk4.RK4` with the state held in registers); compiled with
the raised inlining threshold, they inline and the loop body becomes straight-line
SIMD code (the polynomial sin/cos of ``sincos_k`` needs no library call). Finished runs
are masked, not branched on; a block stops when all its runs have ended.

:func:`lane_step_engine` is the same for one control period under actions given from
outside (:class:`gyrover.engine.step.BatchStep` on a robot declaring ``lanes``): the
plant step of :mod:`gyrover.engine.loop` on the ideal torque robot (no hold, no
disturbance: RK4 sub-steps and the end check), observed exactly.

The sequence per control period and the end codes are those of
:mod:`gyrover.engine.loop` (the end check is its :func:`~gyrover.engine.loop.end_code_k`),
and the results equal the per-run driver's bit for bit (tests/test_engine_lanes.py).
"""

from __future__ import annotations

import threading

import numpy as np
from numba import njit

from .._jit import kernel
from ..control.balance import C_S0, balance_torques_s_k
from ..control.balance import _init as balance_init
from ..model import N_STATE, UA, UG, torque_rates_s_k
from .cache import enable_cache, source_hash
from .entry import Engine
from .loop import end_code_k
from .ops import TR_STATE, TR_T, TR_UA, TR_UG
from .spec import R_DURATION, R_NON_FINITE, BatchSpec

__all__ = ["LANES", "lanes_cover", "lane_engine", "lane_step_engine", "rk4_torque"]

#: Lanes per block: 4 AVX2 doubles x a few registers' worth of runs (16 is slower, 64 no
#: faster on the 2-core development machine; on the AVX-512 Xeon 16, 32 and 64 are alike).
LANES = 32

#: LLVM options of the Prop. 1 lane engine: two vectors of lanes in flight per iteration
#: (the law and RK4 are long dependency chains). Xeon, AVX-512, one thread, CPU time,
#: five alternations: 22.1-25.6 ns per step (median 24.1) against 25.5-26.0 (median
#: 26.0) without. It does not change what each lane computes, so not a bit.
INTERLEAVE = (("-force-vector-interleave=2", "-force-vector-interleave=0"),)

# rows of the block workspace W (each row holds the block's L lanes)
S_, SN_, PP_, PC_, G_, CS_, U_, AL_, RS_, TE_, ML_, NW = (
    0, 8, 16, 21, 26, 29, 30, 32, 33, 34, 35, 36)


def lanes_cover(spec: BatchSpec) -> bool:
    """Whether the lane driver runs ``spec``: both parts declare ``lanes`` and the shapes
    are those of Prop. 1 on the ideal torque robot."""
    c, rb = spec.controller, spec.robot
    return bool(c.lanes and rb.lanes and spec.distance is None and rb.n_state == 8
                and not rb.output_names and not rb.end_reasons
                and spec.g.shape[1] == 3 and spec.pp.shape[1] == 5 and spec.pc.shape[1] == 5)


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
    """The kernel advancing block ``b0`` of ``L`` runs through the whole rollout."""

    @kernel
    def block(b0, S0, PP, PC, G, REF, n_ctrl, n_sub, h, Tc, beta_min, rec_every, o_final,
              o_reason, o_tend, o_maxlean, o_u, o_traj, o_nrec):
        n = S0.shape[0]
        i0 = b0 * L
        nl = min(L, n - i0)
        W = np.zeros(NW * L)
        NR = np.zeros(L, dtype=np.int64)
        cs = np.zeros(1)
        for l in range(L):
            i = i0 + (l if l < nl else 0)  # padding lanes copy the first run, never reported
            for j in range(8):
                W[(S_ + j) * L + l] = S0[i, j]
            for j in range(5):
                W[(PP_ + j) * L + l] = PP[i, j]
                W[(PC_ + j) * L + l] = PC[i, j]
            for j in range(3):
                W[(G_ + j) * L + l] = G[i, j]
            balance_init(S0[i], PC[i], G[i], REF[i], cs)  # exact observation at t = 0
            W[CS_ * L + l] = cs[C_S0]
            W[AL_ * L + l] = 1.0 if l < nl else 0.0
            W[RS_ * L + l] = R_DURATION
            W[TE_ * L + l] = n_ctrl * Tc
        half_pi = 0.5 * np.pi
        for k in range(n_ctrl):
            t = k * Tc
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
            if rec_every > 0 and k % rec_every == 0:
                for l in range(nl):
                    if W[AL_ * L + l] > 0.0:
                        _record_lane(o_traj, NR[l], i0 + l, t, W, S_ * L + l, L,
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
            nalive = 0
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
                W[TE_ * L + l] = t + Tc if ended else W[TE_ * L + l]
                W[AL_ * L + l] = 1.0 if keep else 0.0
                nalive += 1 if keep else 0
            if nalive == 0:
                break
        for l in range(nl):
            i = i0 + l
            t_end = W[TE_ * L + l]
            lean = abs(W[(S_ + 3) * L + l] - half_pi)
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

    return block


def _build() -> Engine:
    block = _make_block(LANES)
    one = _make_block(1)

    @njit(nogil=True, error_model="numpy")
    def blocks(b_lo, b_hi, S0, PP, PC, HP, G, REF, SEED, n_ctrl, n_sub, h, Tc, beta_min,
               tol, stop, rec_every, n_cs, n_em, o_final, o_reason, o_tend, o_maxlean,
               o_dmin, o_tgoal, o_u, o_traj, o_nrec, o_omin, o_omax):
        # o_omin, o_omax: the robot outputs' extremes (a lane robot declares none)
        for b in range(b_lo, b_hi):
            block(b, S0, PP, PC, G, REF, n_ctrl, n_sub, h, Tc, beta_min, rec_every, o_final,
                  o_reason, o_tend, o_maxlean, o_u, o_traj, o_nrec)

    @njit(nogil=True, error_model="numpy")
    def small(S0, PP, PC, HP, G, REF, SEED, n_ctrl, n_sub, h, Tc, beta_min, tol, stop,
              rec_every, n_cs, n_em, o_final, o_reason, o_tend, o_maxlean, o_dmin, o_tgoal,
              o_u, o_traj, o_nrec, o_omin, o_omax):
        # fewer runs than LANES (a single interactive run): one lane per block, no padding
        for b in range(S0.shape[0]):
            one(b, S0, PP, PC, G, REF, n_ctrl, n_sub, h, Tc, beta_min, rec_every, o_final,
                o_reason, o_tend, o_maxlean, o_u, o_traj, o_nrec)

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
        W = np.zeros(15 * L)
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
