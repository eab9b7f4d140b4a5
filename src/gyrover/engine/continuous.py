"""Continuous control: the law evaluated inside scipy's adaptive ``solve_ivp`` (DOP853,
tight tolerances), on the ideal robot. For verification of the sampled engines."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ..control.base import Controller
from ..model import torque_deriv_k, velocity_deriv_k
from .spec import COLUMNS, Result

__all__ = ["simulate_continuous"]


def simulate_continuous(controller: Controller, s0, pp, pc, g, rf, duration, beta_min,
                        record_period, rtol, atol, meta) -> Result:
    """One run of ``controller`` (ideal robot) from the 8-state ``s0`` to ``duration``,
    ending at a fall (event on beta); rows every ``record_period`` and at the end."""
    deriv = torque_deriv_k if controller.plant == "torque" else velocity_deriv_k
    cs = np.zeros(controller.n_memory)
    controller.init(s0, pc, g, rf, cs)
    u = np.zeros(2)
    ds = np.zeros(8)

    def inputs(t, y):
        controller.law(t, y, pc, g, rf, cs, u)
        return u

    def rhs(t, y):
        deriv(pp, y, inputs(t, y), ds)
        return ds.copy()

    def low(t, y):
        return y[3] - beta_min

    def high(t, y):
        return np.pi - beta_min - y[3]

    low.terminal = high.terminal = True
    t_eval = np.arange(0.0, duration, record_period)
    t_eval = np.append(t_eval[t_eval < duration - 1e-12], duration)
    with np.errstate(all="ignore"):
        sol = solve_ivp(rhs, (0.0, duration), s0, method="DOP853", t_eval=t_eval,
                        events=(low, high), rtol=rtol, atol=atol)
    if sol.status == -1:
        raise RuntimeError(f"integration failed: {sol.message}")
    t, Y = sol.t, sol.y.T
    fell = sol.status == 1
    if fell:
        te = float(np.concatenate(sol.t_events).min())
        ye = np.concatenate([y for y in sol.y_events if len(y)])[0]
        t, Y = np.append(t, te), np.vstack([Y, ye])
    U = np.array([inputs(ti, yi).copy() for ti, yi in zip(t, Y, strict=True)])
    if controller.plant == "velocity":
        Y = Y.copy()
        Y[:, 5], Y[:, 7] = U[:, 0], U[:, 1]
    data = np.column_stack([t, Y, U])
    return Result(t, data, COLUMNS, fell, float(t[-1]) if fell else None, meta,
                  "fell" if fell else "duration")
