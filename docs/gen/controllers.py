"""Generators of docs/controllers.md: the linearised line loop and the balance measurements."""

from __future__ import annotations

from functools import cache

import numpy as np

from gyrover._rng import seed_for
from gyrover.control.balance import steady_turn_gamma_dot
from gyrover.params import Params
from gyrover.scenario import engine_kwargs, load_scenario
from gyrover.sim import simulate_batch
from gyrover.studies.robustness import robustness
from gyrover.studies.sampling import uniform_box

from ._common import HALF_PI, mismatch, para, table

#: The generators of this module, by function name.
GENERATED: tuple[str, ...] = ("eigenvalues", "balance_measured", "balance_measured_notes",
                              "prop1_mismatch", "balance_robustness")


def _line_jacobian(v: float, P: Params, wn=7.0, zeta=1.0, kh=2.0, D=0.6) -> np.ndarray:
    """Jacobian at the origin of the improved line loop, straight line at speed v.

    x = (cross-track y, heading error psi, lean delta, lean rate): LOS guidance with its
    feed-forward, the steady-turn lean reference J_m U w_g / G_m, the lean inversion of
    eq. (6); by central differences (the map is linear, so they are exact up to rounding).
    """
    Gm, Jm, R = P.Gm, P.Jm, P.R
    kp, kd, U = wn * wn, 2 * zeta * wn, v / R

    def f(x):
        y, psi, d, dd = x
        wg = kh * (-y / D - psi) - v * psi / D
        dr = Jm * U * wg / Gm
        ua = (Gm * d + kp * (d - dr) + kd * dd) / (Jm * U)
        return np.array([v * psi, ua, dd, -kp * (d - dr) - kd * dd])

    h = 1e-6
    return np.column_stack([(f(h * e) - f(-h * e)) / (2 * h) for e in np.eye(4)])


def _fmt_eigs(ev: np.ndarray) -> str:
    out, skip = [], False
    ev = np.sort_complex(np.round(ev, 6))
    for i, z in enumerate(ev):
        if skip:
            skip = False
            continue
        if abs(z.imag) > 1e-6:
            out.append(f"{z.real:.2f} ± {abs(z.imag):.2f}i")
            skip = i + 1 < len(ev) and abs(ev[i + 1] - np.conj(z)) < 1e-6
        else:
            out.append(f"{z.real:.2f}")
    return ", ".join(out)


def eigenvalues() -> str:
    """The closed-loop eigenvalues of the linearised improved line loop at 0.4-1 m/s."""
    P = Params()
    rows = [[f"{v:.1f} m/s", _fmt_eigs(np.linalg.eigvals(_line_jacobian(v, P)))]
            for v in (0.4, 0.7, 1.0)]
    return "\n".join("   " + ln for ln in table(["v", "eigenvalues (1/s)"], rows).splitlines())


# ------------------------------------------------------------ balance: improved vs Prop. 1
#: Starts per family (the families of controllers.md, "Measured").
N_FAMILY = 200
FAMILIES = ("steady", "spread", "barely rolling")
DURATION = 10.0


#: The channels of :func:`family_starts`, in the order of ``uniform_box``.
FAMILY_RANGES: dict[str, tuple[float, float]] = {
    "e0": (-0.15, 0.15), "abs_alpha_dot0": (0.3, 1.0), "sign": (0.0, 1.0),
    "beta_dot0": (-0.1, 0.1), "scale": (0.7, 1.3), "shift": (-1.0, 1.0), "low": (-0.3, 0.3)}


def family_starts(family: str, n: int = N_FAMILY, seed: int = 7) -> np.ndarray:
    """n balance starts of ``family``, drawn by the one start sampler.

    Base seed ``seed`` plus the family's index (7, 8, 9), channels 0-6 of
    :func:`gyrover.studies.sampling.uniform_box` in the order of :data:`FAMILY_RANGES`:
    steady: |e0| <= 0.15, |alpha_dot0| in 0.3-1 (negative when the ``sign`` draw is below
    1/2), |beta_dot0| <= 0.1, and the steady-turn gamma_dot0 (beta_ddot(0) = 0); spread:
    that gamma_dot0 times 0.7-1.3 plus +-1 rad/s; barely rolling: |gamma_dot0| <= 0.3 rad/s.
    """
    u = uniform_box(seed + FAMILIES.index(family), n, FAMILY_RANGES)
    e0 = u["e0"]
    ad0 = u["abs_alpha_dot0"] * np.where(u["sign"] < 0.5, -1.0, 1.0)
    steady = steady_turn_gamma_dot(Params(), HALF_PI + e0, ad0)
    gd0 = {"steady": steady, "spread": steady * u["scale"] + u["shift"],
           "barely rolling": u["low"]}[family]
    s0 = np.zeros((n, 8))
    s0[:, 3], s0[:, 5], s0[:, 6], s0[:, 7] = HALF_PI + e0, ad0, u["beta_dot0"], gd0
    return s0


#: Base seed of the controller's +-10 % model (channels 0-2; the starts use 7-9).
MISMATCH_SEED = 17


def controller_mismatch(n: int, seed: int = MISMATCH_SEED) -> np.ndarray:
    """The controller's model: m, R, I_x (and I_z with I_x) each off by up to +-10 %."""
    return mismatch(n, seed)


@cache
def family_runs(controller: str, realism: str, period: float) -> dict:
    """Every family under one (law, realism, control period): 10 s runs, compiled engine."""
    sc = load_scenario("balance", controller, overrides={"realism": realism,
                                                         "control_period": period,
                                                         "duration": DURATION})
    kw = engine_kwargs(sc)
    out = {}
    for i, fam in enumerate(FAMILIES):
        s0 = family_starts(fam)
        r = simulate_batch(sc.controller, s0, engine="numba", ctrl_params=controller_mismatch(
            len(s0)), seeds=seed_for(1000 + i, np.arange(len(s0))), **kw)
        fs = r.final_state
        e = np.abs(fs[:, 3] - HALF_PI)
        # upright: the balance task's own criterion (|beta(T) - pi/2| < lean_tolerance)
        upright = sc.task.judge(r.fell, r.reason, fs, r.time_to_goal, sc.values)
        ar = np.abs(fs[:, 5] / s0[:, 5])
        gr = np.abs(fs[:, 7] / s0[:, 7])
        crit = upright & (ar < 0.5) & (gr < 0.5)
        out[fam] = dict(n=len(s0), fell=int(r.fell.sum()), upright=int(upright.sum()),
                        crit=int(crit.sum()), ar=ar[~r.fell], gr=gr[~r.fell],
                        e_max=float(e[~r.fell].max()) if (~r.fell).any() else None,
                        gd0=np.abs(s0[:, 7]), crit_mask=crit, upright_mask=upright,
                        alpha_half=upright & (ar < 0.5))
    return out


def _pct(k: int, n: int) -> str:
    return f"{100 * k / n:.3g}"


def _tri(runs: dict, key: str) -> str:
    return " / ".join(_pct(runs[f][key], runs[f]["n"]) for f in FAMILIES) + " %"


def _p(runs: dict, fams=FAMILIES) -> str:
    ar = np.concatenate([runs[f]["ar"] for f in fams])
    if not len(ar):
        return "-"
    p50, p90 = np.percentile(ar, [50, 90])
    return "< 1e-3" if p90 < 1e-3 else f"{p50:.2g} / {p90:.2g}"


def _same(a: dict, b: dict) -> bool:
    return all(np.array_equal(a[f]["crit_mask"], b[f]["crit_mask"])
               and np.array_equal(a[f]["upright_mask"], b[f]["upright_mask"]) for f in FAMILIES)


def balance_measured() -> str:
    """The "Measured" table: improved and Prop. 1, 200 starts per family, +-10 % model."""
    rows = []
    for realism in ("ideal", "paper"):
        for law, name in (("improved", "improved"), ("paper", "Prop. 1")):
            periods = (1e-3, 5e-3) if (law, realism) != ("paper", "ideal") else (1e-3,)
            res = [family_runs(law, realism, p) for p in periods]
            merge = len(res) == 2 and law == "paper" or (len(res) == 2 and realism == "ideal"
                                                         and _same(*res))
            for p, r in zip(periods, res if not merge else res[:1], strict=False):
                when = "1 ms and 5 ms" if merge else f"{1000 * p:g} ms"
                up = _tri(r, "upright")
                if any(r[f]["fell"] for f in FAMILIES):
                    up += " (" + " / ".join(_pct(r[f]["fell"], r[f]["n"]) for f in FAMILIES) \
                        + " % fell)"
                elif realism == "paper" and p == 1e-3:
                    up += (" (largest final lean error "
                           f"{max(r[f]['e_max'] for f in FAMILIES):.2g} rad)")
                ratio = _p(r)
                if realism == "paper" and law == "improved":
                    ratio += f" (barely rolling: {_p(r, ('barely rolling',))})"
                crit = _tri(r, "crit")
                if merge and law == "paper":
                    crit = " / ".join(f"{_tri(x, 'crit')}" for x in res)
                    if all(x[f]["crit"] == 0 for x in res for f in FAMILIES):
                        crit = "0 %"
                rows.append([f"{realism}, {when}", name, up, crit, ratio])
    return table(["robot, period", "law", "upright (steady / spread / barely rolling)",
                  "criterion", "final `alpha_dot/alpha_dot0`, p50 / p90"], rows)


def balance_measured_notes() -> str:
    """The sentences under the "Measured" table (misses, final wheel rate)."""
    cases = [(r, p) for r in ("ideal", "paper") for p in (1e-3, 5e-3)]
    miss_fast, n_fast, crit_fast = 0, 0, 0
    gr = []
    for realism, p in cases:
        r = family_runs("improved", realism, p)
        for f in FAMILIES:
            fast = r[f]["gd0"] >= 0.6
            n_fast += int(fast.sum())
            crit_fast += int(r[f]["crit_mask"][fast].sum())
            miss_fast += int((~r[f]["crit_mask"] & fast).sum())
            if f != "barely rolling":
                gr.append(r[f]["gr"])
    g50, g90 = np.percentile(np.concatenate(gr), [50, 90])
    first = ("Every miss of the criterion by the improved law is a start with `|gamma_dot0| < "
             "0.6 rad/s`." if miss_fast == 0 else
             f"{miss_fast} misses of the criterion by the improved law are starts with "
             "`|gamma_dot0| >= 0.6 rad/s`.")
    bar = [family_runs("improved", "paper", p)["barely rolling"] for p in (1e-3, 5e-3)]
    alt = [100 * float(np.mean(b["alpha_half"])) for b in bar]
    return para(
        f"{first} Among the other starts it succeeds in {100 * crit_fast / n_fast:.3g} % of "
        "cases, with and without hardware realism. The final wheel rate of the rolling "
        f"families is the floor: `gamma_dot/gamma_dot0` is {g50:.2f} at the median and "
        f"{g90:.2f} at p90 (that is 0.30 plus what has not yet relaxed). For the barely "
        "rolling starts the closest criterion that can be reached (upright and `alpha_dot` "
        f"below half its start) holds for {alt[0]:.3g} % at 1 ms and {alt[1]:.3g} % at 5 ms "
        "under `realism = paper`.")


def prop1_mismatch() -> str:
    """Prop. 1's upright fraction with the +-10 % model (ideal robot), for the prose."""
    r = family_runs("paper", "ideal", 1e-3)
    up = [100 * r[f]["upright"] / r[f]["n"] for f in FAMILIES]
    rp = [family_runs("paper", "paper", p) for p in (1e-3, 5e-3)]
    none = all(x[f]["upright"] == 0 for x in rp for f in FAMILIES)
    return para(
        f"Measured under the same conditions as below, Prop. 1 keeps only {min(up):.0f}-"
        f"{max(up):.0f} % of the runs upright with a ±10 % model mismatch, and "
        + ("none" if none else "few") + " under `realism = paper`.")


ROBUSTNESS_ROWS = (
    ("default (15 s)", "improved", {}),
    ("10 s", "improved", {"duration": 10}),
    ("10 s, 5 ms control", "improved", {"duration": 10, "control_period": 0.005}),
    ("10 s, torque limits 1.5 N m", "improved",
     {"duration": 10, "act_steer_torque_max": 1.5, "act_drive_torque_max": 1.5}),
    ("10 s, lateral push", "improved", {"duration": 10, "push": 1}),
    ("10 s, friction not compensated", "improved", {"duration": 10, "friction_comp": 0}),
    ("10 s, `friction_lean` on (not in the preset)", "improved",
     {"duration": 10, "friction_lean": 1}),
    ("Prop. 1, 10 s", "paper", {"duration": 10}),
    ("Prop. 1, 10 s, `realism = ideal`", "paper", {"duration": 10, "realism": "ideal"}),
)


def balance_robustness() -> str:
    """`gyrover robustness balance` (100 runs, realism = paper, +-10 % plant) per setting."""
    rows = []
    for label, ctrl, over in ROBUSTNESS_ROWS:
        s = robustness("balance", ctrl, runs=100, seed=0, overrides=over)
        n = s["runs"]
        up = s["fell"] == 0  # the ratios of fallen runs mean nothing
        fl = s["final_lean_error"]["max"] if up else None
        a, g = s["final_alpha_dot_ratio"], s["final_gamma_dot_ratio"]
        rows.append([label, f"{100 * s['success'] / n:.0f} %", s["fell"],
                     "-" if fl is None else f"{fl:.2g}",
                     "-" if not up else f"{a['p50']:.2g} / {a['p90']:.2g}",
                     "-" if not up else f"{g['p90']:.2f}",
                     f"{100 * s['rates_below_0.5_of_start'] / n:.0f} %"])
    return table(["setting", "success", "fell", "largest final lean error [rad]",
                  "`alpha_dot` ratio p50 / p90", "`gamma_dot` ratio p90",
                  "both rates below half"], rows)
