"""The reference driver: :attr:`gyrover.engine.loop.Loop.rollout` over the whole batch in
numpy (a Python loop over time, numpy over the runs)."""

from __future__ import annotations

import numpy as np

from .loop import bind_run
from .spec import BatchResult, BatchSpec, batch_result

__all__ = ["rollout_numpy"]


def rollout_numpy(b: BatchSpec) -> BatchResult:
    """Run ``b`` with the loop's kernels as numpy code (component-first arrays)."""
    c, rb, n = b.controller, b.robot, b.n
    loop = bind_run(c, rb, b.distance)
    T = lambda a: np.ascontiguousarray(a.T)  # noqa: E731  (component-first views)
    s, pp, pc, hp, g, rf = T(b.s0), T(b.pp), T(b.pc), T(b.hp), T(b.g), T(b.ref)
    cs = np.zeros((c.n_memory, n))
    em = np.zeros((rb.n_em, n))
    sh = np.zeros((8, n))
    u = np.zeros((2, n))
    work = [np.zeros_like(a) for a in (s, cs, em, u, s, s)]
    K = np.zeros((loop.stages,) + s.shape)
    n_out = len(rb.output_names)
    out = np.zeros((max(n_out, 1), n))
    omin, omax = np.full_like(out, np.inf), np.full_like(out, -np.inf)
    n_rec = (b.n_ctrl // b.rec_every + 2) if b.rec_every else 1
    traj = np.full((n_rec, n if b.rec_every else 1, 11 + n_out), np.nan)
    with np.errstate(all="ignore"):
        maxlean, dmin, tgoal, reason, t_end, nrec = loop.rollout(
            np.arange(n), s, pp, pc, hp, g, rf, b.seed, cs, em, sh, u, *work[:5], K,
            work[5], out, omin, omax, b.n_ctrl, b.n_sub, b.h, b.control_period, b.beta_min,
            b.goal_tolerance, b.stop_at_goal, b.rec_every, traj)
    return batch_result(s.T.copy(), reason, t_end, maxlean, dmin, tgoal, u.T.copy(),
                        traj if b.rec_every else None, nrec, rb, omin.T.copy(),
                        omax.T.copy())
