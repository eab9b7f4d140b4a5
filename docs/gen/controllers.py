"""Generators of docs/controllers.md: the linearised line loop and the balance measurements."""

from __future__ import annotations

from functools import cache

import numpy as np

from gyrover._rng import seed_for
from gyrover.control.balance import steady_turn_gamma_dot
from gyrover.control.registry import get_controller
from gyrover.params import Params
from gyrover.scenario import engine_kwargs, load_scenario
from gyrover.sim import simulate_batch
from gyrover.studies.robustness import robustness
from gyrover.studies.sampling import uniform_box

from . import tracking_findings as tf
from ._common import GOAL, HALF_PI, mismatch, para, run, starts, stats, table

#: The generators of this module, by function name.
GENERATED: tuple[str, ...] = ("eigenvalues", "tracking_lean", "tracking_measured",
                              "tracking_after", "tracking_further", "tracking_line_end",
                              "balance_gd_min", "balance_families", "balance_measured",
                              "balance_measured_notes",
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


# ------------------------------------------------------------ tracking: improved (part H)
def _h_rows(task: str) -> dict[str, list[dict]]:
    """Table H's batches of ``task``: the seeds, the other families, all of them."""
    seeds = [d for _, d in tf._part_h(task)]
    more = tf._part_h_more(task)
    return {"seeds": seeds, "more": [d for _, d in more], "labels": [lb for lb, _ in more]}


def _span(xs, nd: int, unit: str = "") -> str:
    lo, hi = min(xs), max(xs)
    return f"{lo:.{nd}f}{unit}" if f"{lo:.{nd}f}" == f"{hi:.{nd}f}" else \
        f"{lo:.{nd}f}-{hi:.{nd}f}{unit}"


def _fell(ds: list[dict]) -> str:
    k = sum(d["fell"] for d in ds)
    return "None falls." if k == 0 else f"{k} runs fall." if k > 1 else "1 run falls."


@cache
def _line_before_seeds() -> list[dict]:
    """Table H's line starts (seeds 2-4) under the law before issue 15 (no turn planning)."""
    out = []
    for seed in tf.H_SEEDS:
        s0 = starts(200, seed, GOAL["line"])
        out.append(stats("line", run("line", "improved", s0, turn_planning=False), s0))
    return out


def tracking_lean() -> str:
    """Item 1 of "Why it converges": the largest lean of table H's batches."""
    small, big = [], []
    for task in ("position", "line"):
        h = _h_rows(task)
        small += [d["max_lean"] for d in h["seeds"]]
        for lb, d in zip(h["labels"], h["more"], strict=True):
            (big if lb.startswith(f"{task}, lean0 within 0.3") else small).append(d["max_lean"])
    text = para("In the batches of tracking-findings.md, part H, the largest lean error of a "
                f"batch was {_span(small, 2)} rad from starts within 0.1 rad of upright, and "
                f"{_span(big, 2)} rad from starts within 0.3 rad.")
    return "\n".join("   " + ln for ln in text.splitlines())


def tracking_measured() -> str:
    """The "Measured" bullets of position and line (table H, seeds 2-4; line before 15)."""
    p, ln, lb = _h_rows("position")["seeds"], _h_rows("line")["seeds"], _line_before_seeds()

    def reach(ds):
        return f"{sum(d['reached'] for d in ds)} of {sum(d['n'] for d in ds)}"

    def tg(ds):
        return (f"{_span([d['t_goal_median'] for d in ds], 1)} s",
                f"{max(d['t_goal_max'] for d in ds):.1f} s",
                f"{max(d['max_lean'] for d in ds):.2f} rad")

    (pm, px, pl), (lm, lx, ll), (bm, bx, bl) = tg(p), tg(ln), tg(lb)
    seeds = ", ".join(str(s) for s in tf.H_SEEDS[:-1]) + f" and {tf.H_SEEDS[-1]}"
    return "\n".join([
        para(f"- **position**: {reach(p)} starts reach within 0.05 m of the goal, over seeds "
             f"{seeds} with 200 starts each. {_fell(p)} The median time to goal is {pm}; the "
             f"longest is {px}. The largest lean error is {pl}.", "  "),
        para("- **line** (the 5 m default line; starts around its end point, on both sides, "
             f"before and beyond it), with planned turns: {reach(ln)} reach, with a median time "
             f"to goal of {lm} and a longest of {lx}. {_fell(ln)} The largest lean error is "
             f"{ll}. The law before issue 15 (`turn_planning = false`) on the same starts: "
             f"{reach(lb)} reach, {bm} and {bx}, largest lean error {bl}. {_fell(lb)}", "  "),
    ])


def tracking_after() -> str:
    """The "after the goal" bullet (part H, seed 5)."""
    p, ln = tf._part_h_after("position"), tf._part_h_after("line")
    back = p["not_back"] + ln["not_back"]
    ua = max(p["ua"], ln["ua"])
    lim = min(get_controller(t, "improved").gains().alpha_dot_max for t in ("position", "line"))
    return para(
        f"- **after the goal** (seed 5, 200 starts per task): the robot is never more than "
        f"{p['after']:.2f} m (position) or {ln['after']:.2f} m (line) from the goal. "
        + ("In every run it passes" if back == 0 else f"All but {back} runs pass")
        + " within 0.05 m of the goal again in the last 10 s. The largest `|u_alpha|` is "
        f"{ua:.1f} rad/s" + (" (its limit, reached only in brief transients such as the first "
                             "sample)" if ua >= lim * (1 - 1e-9) else "")
        + f"; `|u_gamma| <= {max(p['ug'], ln['ug']):.1f} rad/s`.", "  ")


def tracking_further() -> str:
    """The "Further checks" list (table H, seed 11, 100 starts each)."""
    h = {t: _h_rows(t) for t in ("position", "line")}
    n = {t: dict(zip((lb.split(", ", 1)[1] for lb in h[t]["labels"]), h[t]["more"],
                     strict=True)) for t in h}
    allb = [d for t in h for d in h[t]["more"]]
    ok = all(d["fell"] == 0 and d["reached"] == d["n"] for d in allb)
    far = [n[t]["8-20 m (100)"]["t_goal_max"] for t in ("position", "line")]
    lean = max(n[t]["lean0 within 0.3, beta_dot0 within 1 rad/s (100)"]["max_lean"] for t in n)
    head = ("Further checks, 100 starts each (seed 11), all successful in both tasks:" if ok else
            "Further checks, 100 starts each (seed 11): "
            f"{sum(d['fell'] for d in allb)} fall and "
            f"{sum(d['n'] - d['reached'] for d in allb)} do not reach the goal in all:")
    return "\n".join([
        head, "",
        f"- starts at 8-20 m (longest {far[0]:.1f} s for position, {far[1]:.1f} s for line);",
        "- starts at 0.05-1 m;",
        f"- initial lean up to 0.3 rad with `beta_dot` up to ±1 rad/s (largest lean {lean:.2f} "
        "rad);",
        "- control periods of 10 ms and 20 ms;",
        f"- a ±10% mismatch of m, R and Ix in the controller's model (base seed "
        f"{tf.H_MISMATCH_SEED})."])


def tracking_line_end() -> str:
    """The "Limits" bullet on the line's cross-track error before P2 (part H, seed 5)."""
    a, b = tf._part_h_after("line"), tf._part_h_after("line", False)
    return para(
        "- In the line task, the robot joins the line before P2 when the start leaves room. For "
        f"starts more than 3 m before the end point ({a['room'][0]} of 200, seed 5), the "
        f"cross-track error over the last 0.5 m has a median of {1000 * a['room'][1]:.1f} mm and "
        f"a maximum of {a['room'][2]:.3f} m (before issue 15, the same starts: "
        f"{1000 * b['room'][1]:.1f} mm and {b['room'][2]:.3f} m). From starts abeam of or beyond "
        "the end point, P2 can be reached at an angle. In that set the median is "
        f"{a['other'][1]:.3f} m and the maximum {a['other'][2]:.2f} m (before: "
        f"{b['other'][1]:.3f} m and {b['other'][2]:.2f} m).", "  ")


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


def balance_families() -> str:
    """The list of the start families of "Measured" (ranges drawn, seeds, channels)."""
    st = family_starts("steady")[:, 7]
    return "\n".join([
        para("- **steady**: `|e0| <= 0.15`, `|alpha_dot0|` 0.3-1 rad/s of either sign, "
             "`|beta_dot0| <= 0.1`, and the steady-turn `gamma_dot0` (drawn: "
             f"{st.min():.1f} to {st.max():.1f} rad/s);", "  "),
        "- **spread**: the same, with `gamma_dot0` scaled by 0.7-1.3 and shifted by ±1 rad/s;",
        "- **barely rolling**: `|gamma_dot0| <= 0.3 rad/s`.",
        "",
        para("Each family is drawn by the one start sampler "
             "(`gyrover.studies.sampling.uniform_box`): base seed "
             + ", ".join(str(7 + i) for i in range(len(FAMILIES) - 1))
             + f" and {7 + len(FAMILIES) - 1} for " + ", ".join(FAMILIES[:-1])
             + f" and {FAMILIES[-1]}, run i's "
             + ", ".join(f"`{k}`" for k in FAMILY_RANGES)
             + f" on channels 0-{len(FAMILY_RANGES) - 1}, each uniform in its range (the sign "
             "of `alpha_dot0` is negative where its draw is below 1/2). The controller's m, R "
             f"and I_x factors, uniform in 0.9-1.1, are channels 0-2 under base seed "
             f"{MISMATCH_SEED} (`controllers.controller_mismatch`)."),
    ])


@cache
def family_runs(controller: str, realism: str, period: float, gd_min: float | None = None) -> dict:
    """Every family under one (law, realism, control period): 10 s runs, compiled engine.

    ``gd_min`` overrides the improved law's lowest floor (None: its default).
    """
    over = {"realism": realism, "control_period": period, "duration": DURATION}
    if gd_min is not None:
        over["gd_min"] = gd_min
    sc = load_scenario("balance", controller, overrides=over)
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


def balance_gd_min() -> str:
    """The note under the table of gains: the barely rolling starts with gd_min = 0.1 and 0.3."""
    default = get_controller("balance", "improved").gains().gd_min
    miss = [100 * float(np.mean(~family_runs("improved", "paper", 1e-3, g)["barely rolling"]
                                ["alpha_half"])) for g in (0.1, None)]
    return para(
        "With `gd_min = 0.1`, `alpha_dot` misses half its start (or the run is not upright at "
        f"the end) in {miss[0]:.3g} % of the barely-rolling starts of \"Measured\" below "
        f"(`realism = paper`, 1 ms), against {miss[1]:.3g} % with the default {default:g}.")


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
