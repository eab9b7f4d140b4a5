"""LQR baseline against Prop. 1 (a section of the report, ``gyrover reproduce``).

Both laws balance the disk of eq. (1) with torques (u1, u2), 1 ms zero-order hold. They
optimise different things:

* **LQR** (``balance/lqr``, :mod:`gyrover.control.lqr`) minimises
  ``int (x - x_ref)^T Q (x - x_ref) + u^T R u dt`` for the linearisation about rolling
  at ``gamma_dot_ref`` (10 rad/s by default): it keeps the wheel rolling, since at rest
  the lean cannot be controlled (no linear regulator about rest exists).
* **Prop. 1** (``balance/paper``) optimises no cost: it makes the lean error obey
  ``e''' = -(3e + 5e' + 3e'')`` exactly and brings alpha_dot, hence gamma_dot, to 0 (the
  wheel stops), from the starts of the domain D.

The common objective on which both are scored is the lean-regulation cost
``J = int_0^T (beta - pi/2)^2 + rho (u1^2 + u2^2) dt`` with ``rho = 0.01`` (N m)^-2,
which neither law minimises exactly and which does not charge either for its wheel rate.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["lean_cost", "compare", "lqr_section", "RHO"]

RHO = 0.01  #: torque weight of the common objective [1/(N m)^2]
STARTS = [(0.1, 0.0, 0.5), (-0.2, 0.0, -0.8), (0.3, -0.1, 1.0), (-0.05, 0.05, 0.3)]
NAMES = ("paper", "lqr")


def lean_cost(t: np.ndarray, beta: np.ndarray, u1: np.ndarray, u2: np.ndarray,
              rho: float = RHO) -> float:
    """``int (beta - pi/2)^2 + rho (u1^2 + u2^2) dt`` over recorded rows (trapezoid rule)."""
    f = (beta - 0.5 * math.pi) ** 2 + rho * (u1 * u1 + u2 * u2)
    return float(np.trapezoid(f, t))


def _runs(name: str, T: float, realism: str = "ideal", **start) -> dict:
    from ..run import run_scenario
    from ..scenario import load_scenario

    r = run_scenario(load_scenario("balance", name, overrides=dict(
        duration=T, control_period=1e-3, realism=realism, **start)))
    res = r.result
    return {"fell": r.summary["fell"], "final_e": abs(r.summary["final_lean_error"]),
            "final_gd": r.summary["final_state"]["gamma_dot"],
            "u1_max": float(np.abs(res["u1"]).max()), "u2_max": float(np.abs(res["u2"]).max()),
            "J": lean_cost(res.t, res["beta"], res["u1"], res["u2"]),
            "effort": float(np.trapezoid(res["u1"] ** 2 + res["u2"] ** 2, res.t)),
            "result": res}


def _realism_batch(name: str, n: int, T: float, seed: int) -> dict:
    from ..distributed import run_batch
    from ..scenario import load_scenario
    from ..studies.batch import batch_kwargs

    sc = load_scenario("balance", name, overrides={"realism": "paper", "duration": T})
    kw = batch_kwargs(sc)
    r = run_batch(sc.controller, np.repeat(sc.s0[None], n, 0), base_seed=seed,
                  record_period=0.01, **kw)
    tr = r.trajectory  # (T, N, 11): t, state, u
    e = np.abs(r.final_state[:, 3] - 0.5 * math.pi)
    J = [lean_cost(tr[:, i, 0], tr[:, i, 4], tr[:, i, 9], tr[:, i, 10]) for i in range(n)
         if not r.fell[i]]
    return {"runs": n, "fell": int(r.fell.sum()),
            "final_e_p50": float(np.median(e[~r.fell])) if (~r.fell).any() else None,
            "J_p50": float(np.median(J)) if J else None,
            "u_max": float(np.nanmax(np.abs(tr[:, :, 9:11])))}


def compare(quick: bool = False) -> dict:
    """Measure both laws: per start, region of attraction, realism = paper (module doc)."""
    from ..studies.roa import roa_balance

    T = 8.0 if quick else 15.0
    per_start = []
    for a, b, ad in STARTS:
        start = dict(beta0=math.pi / 2 + a, beta_dot0=b, alpha_dot0=ad)
        row = {"start": (a, b, ad)}
        for n in NAMES:
            row[n] = _runs(n, T, **start)
        per_start.append(row)
    grid = (np.linspace(-1.0, 1.0, 9 if quick else 17), np.linspace(-1.5, 1.5, 9 if quick else 17),
            np.array([-1.0, -0.3, 0.3, 1.0]) if quick else np.linspace(-2.0, 2.0, 8))
    roa = {n: roa_balance(n, beta0_offset=grid[0], beta_dot0=grid[1], alpha_dot0=grid[2],
                          duration=10.0)["summary"] for n in NAMES}
    nreal = 10 if quick else 50
    real = {n: _realism_batch(n, nreal, 10.0, seed=3) for n in NAMES}
    ideal_default = {n: _runs(n, 10.0) for n in NAMES}
    return {"T": T, "per_start": per_start, "roa": roa, "realism": real,
            "ideal_default": ideal_default}


def lqr_section(out: Path, quick: bool = False, progress=None):
    """Report section: LQR baseline against Prop. 1."""
    from ..report import Section
    from ..studies import figures as plots

    c = compare(quick)
    sec = Section("LQR baseline against Prop. 1")
    sec.text(
        "What each law optimises. The LQR (`--controller lqr`, `control.lqr` on "
        "`gyrover.linearize` about straight rolling at gamma_dot_ref = 10 rad/s, Q = "
        "diag(100, 1, 1, 1) on (beta, alpha_dot, beta_dot, gamma_dot), R = I) minimises "
        "its quadratic cost on the linearised plant and keeps the wheel rolling at 10 "
        "rad/s; about rest no linear regulator exists, since the lean is then not "
        "controllable (tests/test_linearize.py). Prop. 1 minimises no cost: it imposes "
        "e''' = -(3e + 5e' + 3e'') and stops the wheel. Common objective: "
        f"J = int (beta - pi/2)^2 + {RHO:g} (u1^2 + u2^2) dt over the run (neither law "
        "minimises it, neither is charged for its wheel rate).")
    rows = []
    for r in c["per_start"]:
        for n in NAMES:
            m = r[n]
            rows.append([*r["start"], n, m["fell"], m["final_e"], m["final_gd"], m["u1_max"],
                         m["u2_max"], m["effort"], m["J"]])
    sec.table(["β(0)−π/2", "β̇(0)", "α̇(0)", "law", "fell", f"|e({c['T']:g} s)|",
               "γ̇ end [rad/s]", "max |u1| [N m]", "max |u2| [N m]", "∫u² dt", "J"], rows)
    f = plots.save(plots.sensor_panels(
        [(f"{n}", c["ideal_default"][n]["result"]) for n in NAMES],
        "Prop. 1 and LQR from the default balance start (1 ms ZOH)"), out / "lqr_vs_prop1.png")
    sec.figure(f, "Prop. 1 (stops the wheel) and the LQR baseline (keeps rolling at 10 "
                  "rad/s) from the default start beta(0) = pi/2 + 0.1, alpha_dot(0) = 0.5.")
    rows = []
    for n in NAMES:
        s = c["roa"][n]
        rows.append([n, s["n_runs"], s["n_converged"], s["n_converged"] / s["n_runs"],
                     s["n_in_D"], s["fraction_of_D_converged"], s["n_fell"]])
    g = c["roa"]["paper"]["grid"]
    sec.text(f"Region of attraction on the same grid of starts (beta(0) - pi/2 over "
             f"[{g['beta0_offset'][0]:g}, {g['beta0_offset'][1]:g}] x beta_dot(0) over "
             f"[{g['beta_dot0'][0]:g}, {g['beta_dot0'][1]:g}] x {g['alpha_dot0'][2]} values "
             f"of alpha_dot(0), gamma_dot(0) of the steady turn; success: "
             f"{c['roa']['paper']['criterion']}).")
    sec.table(["law", "runs", "converged", "fraction", "in D", "fraction of D converged",
               "fell"], rows)
    rows = [[n, c["realism"][n]["runs"], c["realism"][n]["fell"],
             c["realism"][n]["final_e_p50"], c["realism"][n]["J_p50"],
             c["realism"][n]["u_max"], c["ideal_default"][n]["J"]] for n in NAMES]
    sec.text("Sensitivity to realism = paper (sensors and estimator, torque limits of 3 N m "
             "and lag, friction; seeded noise), from the default start, 10 s, against the "
             "ideal run from the same start.")
    sec.table(["law", "runs", "fell", "final |e| p50 [rad]", "J p50", "max |u| [N m]",
               "J ideal"], rows)
    sec.text("Reproduce: `gyrover reproduce`; this section alone: "
             "`python -m gyrover.interop.compare --out DIR`.")
    if progress:
        progress()
    return sec


def main(argv: list[str] | None = None) -> int:
    """``python -m gyrover.interop.compare [--quick] [--out DIR]``: this section alone."""
    import argparse

    from ..report import Report

    ap = argparse.ArgumentParser(prog="python -m gyrover.interop.compare",
                                 description="LQR baseline against Prop. 1 (report section)")
    ap.add_argument("--out", type=Path, default=Path("report-lqr"))
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    r = Report("LQR baseline against Prop. 1", "")
    r.add(lqr_section(a.out, quick=a.quick))
    print(r.write(a.out))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
