"""The report's section on regions of attraction (``gyrover reproduce``).

One map per task from :mod:`gyrover.studies.roa`, and for balance a check of one start of
D that fails with 1 ms control, re-simulated with the law sampled every 0.1 ms.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..control import UnknownControllerError, get_controller
from ..run import run_scenario
from ..scenario import load_scenario
from ..studies.figures import roa_balance_figure, roa_tracking_figure
from ..studies.roa import default_tracking_axes, roa_balance, roa_tracking
from .document import Section

__all__ = ["roa_section"]

HALF_PI = 0.5 * math.pi


def roa_section(out: str | Path, quick: bool = False, progress=None):
    """One region-of-attraction map per task, as a :class:`gyrover.report.Section`.

    For ``gyrover reproduce``: balance (Prop. 1 vs D), position and line (the
    ``improved`` controllers when registered, else ``paper``). ``progress`` is called
    after each map.
    """
    out = Path(out)
    sec = Section("Regions of attraction (batched runs)")
    if quick:
        rb = roa_balance(beta0_offset=np.linspace(-1.0, 1.0, 9),
                         beta_dot0=np.linspace(-1.5, 1.5, 9), alpha_dot0=[-1.0, 0.5],
                         duration=6.0)
    else:
        rb = roa_balance()
    s = rb["summary"]
    f = roa_balance_figure(rb, out / "roa_balance.png")
    frac = s["fraction_of_D_converged"]
    sec.text(
        f"Prop. 1 (balance/{s['controller']}, 1 ms sampled control) from "
        f"{s['n_runs']} starts on a grid of beta(0) - pi/2, beta_dot(0) and alpha_dot(0), "
        f"gamma_dot(0) of the steady turn; converged = {s['criterion']}. "
        f"{s['n_in_D']} starts lie in D (sigma < pi/2); "
        f"{'none' if frac is None else f'{100 * frac:.1f}%'} of them converge "
        f"({s['n_in_D_not_converged']} do not, {s['n_fell_in_D']} fall). Outside D, "
        f"{s['n_converged_outside_D']} of {s['n_runs'] - s['n_in_D']} starts converge too: "
        f"D is sufficient, not necessary."
    )
    by_ad = ", ".join(f"{float(k):+.2f}: {'-' if v is None else f'{100 * v:.0f}%'}"
                      for k, v in s["fraction_of_D_converged_by_alpha_dot0"].items())
    sec.text(f"Fraction of D that converges, by alpha_dot(0) [rad/s]: {by_ad}.")
    bad = np.argwhere(rb["in_D"] & ~rb["converged"])
    if len(bad):
        i, j, k = bad[len(bad) // 2]
        A, Bd, Ad = (rb["axes"][n] for n in ("beta0_offset", "beta_dot0", "alpha_dot0"))
        # the same start through the scenario, the law sampled every 0.1 ms, judged by
        # the task's criterion at the map's tolerance
        fine = run_scenario(load_scenario("balance", s["controller"], overrides={
            "beta0": HALF_PI + float(A[i]), "alpha_dot0": float(Ad[k]),
            "beta_dot0": float(Bd[j]), "gamma_dot0": float(rb["gamma_dot0"][i, j, k]),
            "duration": s["duration"], "control_period": 1e-4, "max_step": 1e-4,
            "record_period": 0.1, "lean_tolerance": s["tol"]})).summary
        e_end, ok = abs(fine["final_lean_error"]), fine["success"]
        sec.text(
            f"Check of one start of D that does not converge with 1 ms control (beta(0) - "
            f"pi/2 = {A[i]:.3g}, beta_dot(0) = {Bd[j]:.3g}, alpha_dot(0) = {Ad[k]:.3g}, "
            f"gamma_dot(0) = {rb['gamma_dot0'][i, j, k]:.3g} rad/s): with the law sampled "
            f"every 0.1 ms it {'converges' if ok else 'does not converge either'} "
            f"(final |beta - pi/2| = {e_end:.1e} rad"
            f"{', fell' if fine['fell'] else ''}). "
            + ("The starts of D that fail at 1 ms are a sampling effect (small alpha_dot(0) "
               "means a large steady-turn wheel rate), not a counterexample to Prop. 1."
               if ok else ""))
    sec.figure(f, "Balance: converged starts (colour) against the domain D of Prop. 1 "
                  "(inside the black polygon, sigma = pi/2).")
    rows = [["balance", s["controller"], s["n_runs"], s["n_converged"] / s["n_runs"],
             s["wall_time_s"]]]
    if progress:
        progress()
    for task in ("position", "line"):
        name = None
        for cand in ("improved", "paper"):
            try:
                get_controller(task, cand)
                name = cand
                break
            except UnknownControllerError:
                continue
        if name is None:
            continue
        if quick:
            sc = load_scenario(task, name)
            X, Y = default_tracking_axes(task, sc)
            rt = roa_tracking(task, name, x0=X[::4], y0=Y[::4], alpha0=[0.0, math.pi / 2],
                              duration=20.0)
        else:
            rt = roa_tracking(task, name)
        st = rt["summary"]
        f = roa_tracking_figure(rt, out / f"roa_{task}.png")
        sec.figure(f, f"{task}/{name}: success over the start position (fraction of "
                      f"{len(st['grid']['alpha0'])} headings) and median time to goal; "
                      f"{st['criterion']}.")
        rows.append([task, name, st["n_runs"], st["success_rate"], st["wall_time_s"]])
        if progress:
            progress()
    sec.table(["task", "controller", "runs", "success rate", "wall time [s]"], rows)
    return sec

