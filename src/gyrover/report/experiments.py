"""The paper's experiments (Sec. 7) as scenarios: the sections of ``gyrover reproduce``.

Each ``*_section`` function runs one experiment, writes its figures into the report
directory and returns a :class:`~gyrover.report.Section` with the measured outcomes.
Success is always the task's criterion (:func:`gyrover.studies.batch.success`), and the
criterion's words in the text come from the task (:func:`gyrover.studies.batch.criterion`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..control.balance import closed_form_lean_error
from ..model import SA, SB, STATE_NAMES, SX, SY
from ..run import RunOutput, run_scenario
from ..scenario import load_scenario
from ..sim import simulate_batch
from ..studies import figures as plots
from ..studies import turns as ts
from ..studies.batch import batch_kwargs, criterion, success
from ..studies.robustness import SPREAD, robustness
from ..studies.sampling import uniforms
from ..tasks import GOAL_TOLERANCE
from .document import Section

__all__ = ["run", "balance_section", "tracking_section", "route_section", "turn_section",
           "realism_section", "robustness_section", "spread_study", "random_starts",
           "REALISM_CONTROLLERS"]


def run(task: str, controller: str = "paper", **overrides) -> RunOutput:
    """Run a scenario given as keyword overrides (the same keys as ``--set``)."""
    return run_scenario(load_scenario(task, controller, overrides=overrides))


def balance_section(out: Path, quick: bool = False, progress=None) -> Section:
    """Sec. 4 / Sec. 7.1: Prop. 1 against its closed form, sampled control, and k1."""
    sec = Section("Balance control (Sec. 4, Prop. 1; Sec. 7.1)")
    T = 8.0 if quick else 15.0
    a = 0.1
    start = dict(beta0=math.pi / 2 + a, alpha_dot0=0.5, beta_dot0=0.0)
    cont = run("balance", duration=T, control_period=0.0, **start)
    samp = run("balance", duration=T, control_period=1e-3, **start)
    s = cont.summary
    c0 = s["beta_ddot0"]
    e_cf = closed_form_lean_error(cont.result.t, a, 0.0, c0)
    dev = float(np.max(np.abs(cont.result["beta"] - math.pi / 2 - e_cf)))
    e_cf_s = closed_form_lean_error(samp.result.t, a, 0.0, c0)
    dev_s = float(np.max(np.abs(samp.result["beta"] - math.pi / 2 - e_cf_s)))
    f1 = plots.save(plots.lean_vs_closed_form(
        cont.result, e_cf, "Prop. 1: lean error against the closed form of Sec. 4",
        sampled=samp.result), out / "balance_closed_form.png")
    f2 = plots.save(plots.sensor_panels(
        [("Prop. 1, 1 ms ZOH", samp.result)], "Balance control (cf. Fig. 8)"),
        out / "fig08_balance.png")
    sec.text(
        f"Start: beta(0) = pi/2 + {a}, beta_dot(0) = 0, alpha_dot(0) = 0.5 rad/s and the "
        f"rolling rate of a steady turn, gamma_dot(0) = {s['gamma_dot0']:.3f} rad/s "
        f"(beta_ddot(0) = 0). sigma = {s['sigma']:.3f} < pi/2, so the start lies in D. "
        f"With continuous control (adaptive DOP853) the lean error follows the closed-form "
        f"solution of e''' = -(3e + 5e' + 3e'') to **{dev:.1e} rad** over {T:g} s. With the "
        f"law sampled every 1 ms (zero-order hold, RK4) the deviation from the closed form "
        f"is at most {dev_s:.1e} rad and the final lean error is "
        f"{samp.summary['final_lean_error']:.1e} rad; the steering rate decays like "
        f"e^(-t/2) to {samp.summary['final_state']['alpha_dot']:.2e} rad/s and the wheel "
        f"rate to {samp.summary['final_state']['gamma_dot']:.2e} rad/s."
    )
    sec.figure(f1, "Lean error β − π/2: simulation against the closed form; the lower panel "
                   "shows the deviation (continuous control, and 1 ms zero-order hold).")
    sec.figure(f2, "Sensor data in the balance control (cf. the paper's Fig. 8): lean, lean "
                   "rate, steering rate, wheel rate and the computed torques, 1 ms control.")
    if progress:
        progress()

    # several starts inside D
    rows = []
    starts = [(0.1, 0.0, 0.5), (-0.2, 0.0, -0.8), (0.3, -0.1, 1.0), (-0.05, 0.05, 0.3)]
    for a_, b_, ad_ in starts:
        kw = dict(beta0=math.pi / 2 + a_, beta_dot0=b_, alpha_dot0=ad_, duration=T)
        rc = run("balance", control_period=0.0, **kw)
        rs = run("balance", control_period=1e-3, **kw)
        ecf = closed_form_lean_error(rc.result.t, a_, b_, rc.summary["beta_ddot0"])
        rows.append([a_, b_, ad_, rc.summary["sigma"], rc.summary["in_domain_D"],
                     float(np.max(np.abs(rc.result["beta"] - math.pi / 2 - ecf))),
                     abs(rs.summary["final_lean_error"]), rs.summary["fell"]])
    sec.text("Several starts (gamma_dot(0) of the steady turn unless noted): deviation of the "
             "continuous-control lean error from the closed form, and the final lean error "
             "with 1 ms sampled control.")
    sec.table(["β(0)−π/2", "β̇(0)", "α̇(0)", "σ", "in D", "max |e − closed form|",
               f"|e({T:g} s)|, 1 ms", "fell"], rows)
    if progress:
        progress()

    # Sec. 7.1: k1 widens the range of starts
    rows = []
    runs_k = []
    for k1 in (1.0, 3.0, 10.0):
        r = run("balance", beta0=math.pi / 2 + 0.2, alpha_dot0=1.0, gamma_dot0=0.0, k1=k1,
                duration=T)
        runs_k.append((f"k1 = {k1:g}", r.result))
        rows.append([k1, r.summary["sigma"], r.summary["in_domain_D"],
                     r.summary["max_abs_lean_error"], r.summary["fell"],
                     abs(r.summary["final_lean_error"])])
    f3 = plots.save(plots.sensor_panels(runs_k, "Sec. 7.1: modified u6 with gain k1, start "
                                        "outside D"), out / "balance_k1.png")
    k1_1, k1_hi = rows[0], rows[-1]

    def outcome(r):
        return "falls" if r[4] else f"converges (final |e| = {r[5]:.1e} rad)"

    sec.text(
        "Sec. 7.1 claims that the modified u6 (gain k1) works from a wider range of starts. "
        "Start far outside D: beta(0) = pi/2 + 0.2, alpha_dot(0) = 1 rad/s, wheel at rest, so "
        f"beta_ddot(0) = -G_m cos(beta) is large and sigma = {k1_1[1]:.2f} >> pi/2. "
        f"Prop. 1 (k1 = 1) {outcome(k1_1)} with a largest lean excursion of "
        f"{k1_1[3]:.2f} rad; with k1 = {k1_hi[0]:g} the law {outcome(k1_hi)} and the "
        f"excursion is {k1_hi[3]:.2f} rad. D is a sufficient condition only."
    )
    sec.table(["k1", "σ", "in D", "max |β−π/2|", "fell", "final |β−π/2|"], rows)
    sec.figure(f3, "Balance from a start outside D for k1 = 1 (Prop. 1), 3 and 10.")
    if progress:
        progress()
    return sec


def _tracking_row(name: str, r: RunOutput) -> list:
    s = r.summary
    return [name, s["time_to_goal"] is not None, s["time_to_goal"], s["final_distance_to_goal"],
            s.get("final_distance_to_line"), s["max_abs_lean_error"], s["fell"], s["t_fall"]]


TRACKING_HEADERS = ["controller", f"reached {GOAL_TOLERANCE:g} m", "time to goal [s]",
                    "final distance [m]", "final distance to line [m]", "max |β−π/2| [rad]",
                    "fell", "t_fall [s]"]


def random_starts(task: str, n: int, seed: int, ref: np.ndarray) -> np.ndarray:
    """Starts at 1-8 m from the goal (position) or the line's start (line), any heading,
    lean within 0.1 rad of upright, at rest: the spread of the issue's acceptance test.
    Drawn by the one start sampler (:func:`gyrover.sampling.uniforms`)."""
    u = uniforms(seed, n, 4)
    d = 1.0 + 7.0 * u[:, 0]
    ang = math.pi * (2 * u[:, 1] - 1)
    centre = ref[:2] if task == "position" else np.zeros(2)
    s0 = np.zeros((n, len(STATE_NAMES)))
    s0[:, SX] = centre[0] + d * np.cos(ang)
    s0[:, SY] = centre[1] + d * np.sin(ang)
    s0[:, SA] = math.pi * (2 * u[:, 2] - 1)
    s0[:, SB] = math.pi / 2 + 0.1 * (2 * u[:, 3] - 1)
    return s0


def spread_study(task: str, controller: str, n: int, seed: int = 2024,
                 duration: float = 40.0) -> dict:
    """Success of one controller over ``n`` random starts (compiled batch engine), by the
    task's criterion; ``criterion`` says it in words."""
    sc = load_scenario(task, controller, overrides={"control_period": 1e-3})
    s0 = random_starts(task, n, seed, sc.ref)
    b = simulate_batch(sc.controller, s0, engine="numba", **batch_kwargs(sc, duration))
    reached = ~np.isnan(b.time_to_goal)
    ok = success(sc, b)
    return {
        "task": task, "controller": controller, "runs": n, "success": int(ok.sum()),
        "fell": int(b.fell.sum()), "reached": int(reached.sum()),
        "time_to_goal_median": float(np.nanmedian(b.time_to_goal)) if reached.any() else None,
        "time_to_goal_max": float(np.nanmax(b.time_to_goal)) if reached.any() else None,
        "closest_median": float(np.nanmedian(b.min_distance)),
        "criterion": criterion(sc, duration),
    }


def tracking_section(task: str, out: Path, quick: bool = False, progress=None) -> Section:
    """Sec. 7.2 (position) or 7.3 (line): the paper's laws and the improved one, side by side."""
    title = {"position": "Point-to-point control (Sec. 5, Prop. 2; Sec. 7.2)",
             "line": "Line tracking (Sec. 6, Prop. 3; Sec. 7.3)"}[task]
    fig_xy, fig_ts = {"position": ("fig09_position_xy.png", "fig10_position_sensors.png"),
                      "line": ("fig12_line_xy.png", "fig13_line_sensors.png")}[task]
    sec = Section(title)
    T = 20.0 if quick else 40.0
    names = ["paper", "paper-tanh", "improved"]
    runs = {n: run(task, n, duration=T) for n in names}
    if progress:
        progress()
    sc = runs["improved"].scenario
    kw: dict = {}
    if task == "position":
        kw["goal"] = tuple(sc.ref[:2])
        start = f"({sc.values['x0']:g} m, {sc.values['y0']:g} m)"
        what = f"from {start} to the goal ({sc.ref[0]:g}, {sc.ref[1]:g})"
    else:
        kw["line"] = ((0.0, 0.0), (sc.values["line_x2"], sc.values["line_y2"]))
        what = (f"along the line from the origin to ({sc.values['line_x2']:g} m, "
                f"{sc.values['line_y2']:g} m), starting at ({sc.values['x0']:g}, "
                f"{sc.values['y0']:g})")
    f1 = plots.save(plots.xy_paths([(n, r.result) for n, r in runs.items()],
                                   f"{task}: contact-point paths (cf. Fig. "
                                   f"{9 if task == 'position' else 12})", **kw), out / fig_xy)
    f2 = plots.save(plots.sensor_panels([(n, r.result) for n, r in runs.items()],
                                        f"{task}: sensor data (cf. Fig. "
                                        f"{10 if task == 'position' else 13})",
                                        inputs="velocity"), out / fig_ts)
    sec.text(f"The robot is driven {what} with the velocity-command model of eq. (18) "
             f"(ideal rate tracking), control sampled every 1 ms, for {T:g} s. "
             "`paper` is the published law with Sgn/Θ, `paper-tanh` the Sec. 7.2 variant "
             "with Tanh/Uanh (eqs. 30-31), `improved` the controller of docs/controllers.md.")
    sec.table(TRACKING_HEADERS, [_tracking_row(n, r) for n, r in runs.items()])
    sec.figure(f1, "Contact-point paths; circles mark the start, squares the end.")
    sec.figure(f2, "Lean, lean rate, steering rate, wheel rate and the rate commands.")
    if progress:
        progress()
    n = 20 if quick else 100
    rows = []
    for name in names:
        st = spread_study(task, name, n, duration=T)
        rows.append([name, st["runs"], st["success"], st["fell"], st["time_to_goal_median"],
                     st["time_to_goal_max"], st["closest_median"]])
    sec.text(f"Spread: {n} random starts (seeded), 1-8 m from the "
             f"{'goal' if task == 'position' else 'line start'}, any heading, lean within "
             f"0.1 rad of upright, at rest; success = {st['criterion']}.")
    sec.table(["controller", "runs", "success", "fell", "median time to goal [s]",
               "max time to goal [s]", "median closest approach [m]"], rows)
    if progress:
        progress()
    return sec


def route_section(out: Path, quick: bool = False, progress=None) -> Section:
    """Fig. 5: a route of connected straight segments with right-angle turns."""
    sec = Section("Routes along connected corridors (Fig. 5)")
    wp = "0,0 4,0 4,4 0,4"
    r = run("route", "improved", waypoints=wp, duration=30.0 if quick else 60.0)
    pts = np.array([[float(v) for v in p.split(",")] for p in wp.split()])
    f = plots.save(plots.xy_paths([("improved", r.result)], "route: contact-point path",
                                  waypoints=pts), out / "route_xy.png")
    s = r.summary
    sec.text(f"Waypoints {wp} (three segments, two right-angle turns), improved line "
             f"tracking per segment, switching at each end point. Final distance to the last "
             f"waypoint: {s['final_distance_to_goal']:.3f} m; time to reach it: "
             f"{s['time_to_goal']} s; fell: {s['fell']}; max lean error "
             f"{s['max_abs_lean_error']:.3f} rad.")
    sec.figure(f, "Route following: contact-point path and the waypoints.")
    if progress:
        progress()
    return sec


def turn_section(out: Path, quick: bool = False, progress=None) -> Section:
    """Issue 15: the improved line law turning round, before and with planned turns."""
    sec = Section("Line tracking that turns round: planned turns (issue 15)")
    offsets, heads = ((-1.0, 0.0, 1.0), 8) if quick else (ts.OFFSETS, ts.N_HEADINGS)
    st = ts.turn_study(offsets, heads)
    f = plots.save(ts.figure(st), out / "line_turns.png")
    s = ts.summary(st)
    b, a = s["before issue 15"], s["planned turns"]
    sec.text(
        f"Starts abeam of the first point of the line from the origin to ({st.line[0]:g}, "
        f"{st.line[1]:g}) m, {len(st.offsets)} offsets from {st.offsets.min():+g} to "
        f"{st.offsets.max():+g} m, {len(st.headings)} headings all round; ideal sensing, 1 ms "
        "control. The improved line law before issue 15 (`turn_planning = false`) turns "
        "round at cruise speed and swings wide: once a fifth of the line is covered it is up "
        f"to **{b['worst_after_fifth']:.2f} m** off the line ({b['within_criterion']} of "
        f"{b['runs']} starts within {ts.CRITERION:g} m). With planned turns (the default; "
        "docs/controllers.md, \"Planned turns\") the speed is chosen from the heading and "
        "the distance to the line so that the steady turning radius keeps the overshoot "
        f"small: at most **{a['worst_after_fifth']:.3f} m** ({a['within_criterion']} of "
        f"{a['runs']} within {ts.CRITERION:g} m), every start reaches the end (median "
        f"{a['time_to_goal_median']:.2f} s, longest {a['time_to_goal_max']:.2f} s, against "
        f"{b['time_to_goal_median']:.2f} s and {b['time_to_goal_max']:.2f} s before). "
        "The full study is regenerated by `make docs` (`python -m docs.gen turns.table "
        "turns.totals`).")
    sec.table(["offset [m]", "law", "worst cross-track after L/5 [m]", "at heading [deg]",
               f"within {ts.CRITERION:g} m", "reached P2", "time to P2 median [s]",
               "max [s]"],
              [[c.strip().strip("*") for c in r.strip("|").split("|")]
               for r in ts.table_markdown(st).split("\n")[2:]])
    sec.figure(f, "Worst cross-track error once a fifth of the line is covered (top) and time "
                  "to the end (bottom) against the start heading, one curve per start offset.")
    if progress:
        progress()
    return sec


REALISM_CONTROLLERS = {"balance": ["paper", "improved"],
                       "position": ["paper", "paper-tanh", "improved"],
                       "line": ["paper", "paper-tanh", "improved"]}


def realism_section(out: Path, quick: bool = False, progress=None) -> Section:
    """Sec. 7 reproduced on the simulated hardware (``realism=paper``)."""
    sec = Section("Sec. 7 on the simulated robot (realism = paper)")
    sec.text("The same experiments with `realism=paper`: the controller sees the state "
             "estimated from the encoders, gyros, tilt sensor and the 768 x 576 camera "
             "(docs/hardware.md); the steering and drive motors have torque limits, a "
             "torque lag and, for rate commands, inner PI velocity loops; joint friction of "
             "eq. (29) acts in the torque model of eq. (1) and the controller compensates it "
             "with the same model, as the paper does. One seeded run per law.")
    rows = []
    for task, names in REALISM_CONTROLLERS.items():
        T = 10.0 if task == "balance" else (20.0 if quick else 40.0)
        runs = {n: run(task, n, duration=T, realism="paper", seed=1) for n in names}
        for n, r in runs.items():
            s = r.summary
            rows.append([task, n, s["fell"], s["t_fall"], s.get("time_to_goal"),
                         s.get("final_distance_to_goal"), abs(s["final_lean_error"]),
                         s["max_abs_lean_error"]])
        fig = {"balance": "fig08_balance_realism.png", "position": "fig10_position_realism.png",
               "line": "fig13_line_realism.png"}[task]
        f = plots.save(plots.sensor_panels(
            [(n, r.result) for n, r in runs.items()], f"{task}, realism = paper: true states "
            "(sensor-data plot)", inputs=runs[names[0]].scenario.controller.plant), out / fig)
        sec.figure(f, f"{task} with realism = paper: lean, lean rate, steering and wheel rates, "
                      "and the commands.")
        if task != "balance":
            sc = runs["improved"].scenario
            kw = ({"goal": tuple(sc.ref[:2])} if task == "position" else
                  {"line": ((0.0, 0.0), (sc.values["line_x2"], sc.values["line_y2"]))})
            f = plots.save(plots.xy_paths([(n, r.result) for n, r in runs.items()],
                                          f"{task}, realism = paper: paths", **kw),
                           out / fig.replace("realism", "realism_xy"))
            sec.figure(f, f"{task} with realism = paper: contact-point paths.")
        if progress:
            progress()
    sec.table(["task", "controller", "fell", "t_fall [s]", "time to goal [s]",
               "final distance [m]", "final |β−π/2| [rad]", "max |β−π/2| [rad]"], rows)
    return sec


def robustness_section(out: Path, quick: bool = False, progress=None) -> Section:
    """Monte Carlo robustness with realism = paper (``gyrover robustness``)."""
    sec = Section("Robustness: 100 seeded variations per task (realism = paper)")
    n = 20 if quick else 100
    rows = []
    crit: dict[str, str] = {}
    for task, names in REALISM_CONTROLLERS.items():
        ov = {"duration": 10.0} if task == "balance" else ({"duration": 20.0} if quick else {})
        for name in names:
            r = robustness(task, name, runs=n, seed=7, overrides=ov)
            crit[task] = r["criterion"]
            ttg = r.get("time_to_goal", {})
            rows.append([task, name, r["runs"], r["success_rate"], r["fell"],
                         ttg.get("p50"), ttg.get("p90"), r["max_abs_lean_error"]["p50"],
                         r["max_abs_lean_error"]["p90"], r.get("rates_below_0.5_of_start")])
        if progress:
            progress()
    sec.text(f"Each run varies the sensor-noise seed, the plant's m, R and I_x (each by a "
             f"factor uniform in [0.9, 1.1]; the controller keeps the nominal model) and the "
             f"start (lean +-{SPREAD['beta0']:g} rad; tracking: position +-{SPREAD['x0']:g} m, "
             f"heading +-{SPREAD['alpha0']:g} rad; balance: alpha_dot(0) "
             f"+-{100 * SPREAD['alpha_dot0']:g} %, gamma_dot(0) of the steady turn). Success is "
             f"each task's criterion (the same in every study; docs/scenarios.md): tracking, "
             f"{crit['position']}; balance, {crit['balance']}. The last column counts the balance "
             f"runs that also brought |alpha_dot| and |gamma_dot| below half their start, as "
             f"Prop. 1 claims. Reproduce one line with e.g. "
             f"`gyrover robustness position --controller improved --runs {n} --seed 7`.")
    sec.table(["task", "controller", "runs", "success rate", "fell", "time to goal p50 [s]",
               "p90 [s]", "max |β−π/2| p50 [rad]", "p90 [rad]", "balance: rates < 1/2 start"],
              rows)
    return sec
