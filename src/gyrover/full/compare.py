"""The simplified model vs the full robot: the paper's starts on both, and the
standstill region of attraction against the flywheel's momentum.

``python -m gyrover.full.compare [--quick]`` prints both tables as Markdown (the numbers
in ``docs/full-robot.md`` come from it; ``--numbers`` prints the other figures quoted
there; ``--sweep`` the model-following loop over its reference limits; ``--reach [--far]
[KEY=VALUE ...]`` the goal-reach map over starts and those limits; ``--map FILE.png``
adds the standstill ROA map over lean and lean rate);
:func:`full_robot_section` is the report's section.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from ..report import Section
from .params import FullParams

__all__ = ["compare_starts", "standstill_roa", "full_robot_section", "CASES"]

#: (task, controller) on the paper's starts (the tasks' default starts; Figs. 8-13)
CASES: tuple[tuple[str, str], ...] = (
    ("balance", "paper"), ("balance", "improved"), ("position", "paper"),
    ("position", "improved"), ("line", "paper"), ("line", "improved"),
)
#: how the full robot realises the disk laws: (label, scenario keys); a row whose keys
#: include gains a law does not have is skipped for that law
VARIANTS: tuple[tuple[str, dict], ...] = (
    ("full, direct tilt", {"inner_loop": "direct"}),
    ("full, track", {"inner_loop": "track"}),
    ("full, track + h", {"inner_loop": "track", "h_comp": 1.0}),
    ("full, model", {"inner_loop": "model"}),
    ("full, model + h", {"inner_loop": "model", "h_comp": 1.0}),
)


def _xy_distance(t_a, xy_a, t_b, xy_b) -> float:
    """Largest distance between two contact paths over their common time span."""
    T = min(t_a[-1], t_b[-1])
    ts = np.linspace(0.0, T, 200)
    d = [np.hypot(np.interp(ts, t_a, xy_a[:, 0]) - np.interp(ts, t_b, xy_b[:, 0]),
                  np.interp(ts, t_a, xy_a[:, 1]) - np.interp(ts, t_b, xy_b[:, 1]))]
    return float(np.max(d))


def _goal(task: str, s: dict, fell: bool) -> str:
    """Goal reached: balance, the final lean within the task's lean tolerance; tracking,
    within the goal tolerance at some time of the run; never after a fall."""
    from ..tasks.base import LEAN_TOLERANCE

    if fell:
        return "no"
    if task == "balance":
        return "yes" if abs(s["final_lean_error"]) < LEAN_TOLERANCE else "no"
    return "yes" if s.get("time_to_goal") is not None else "no"


def compare_starts(quick: bool = False) -> list[list]:
    """One row per (case, robot): end, goal reached, final lean error, time to goal, final
    distance, distance of the contact path from the disk's. The disk is the simplified
    model of the same robot (``FullParams().disk_params()``: the model the laws use on the
    full robot too)."""
    from ..control import get_controller
    from ..run import run_scenario
    from ..scenario import load_scenario
    from .run import load_full_scenario, run_full

    dp = FullParams().disk_params().model_dump()
    rows = []
    for task, name in CASES:
        T = (10.0 if quick else 15.0) if task == "balance" else (20.0 if quick else 40.0)
        disk = run_scenario(load_scenario(task, name, overrides={"duration": T, **dp}))
        ds = disk.summary
        t_d = disk.result.t
        xy_d = np.column_stack([disk.result["x"], disk.result["y"]])
        rows.append([task, name, "disk", "fell" if ds["fell"] else "ran",
                     _goal(task, ds, ds["fell"]), ds["final_lean_error"],
                     ds.get("time_to_goal"), ds.get("final_distance_to_goal"), 0.0])
        gain_keys = set(get_controller(task, name).gains.model_fields)
        for label, keys in VARIANTS:
            law_keys = set(keys) - {"inner_loop", "h_comp"}
            if not law_keys <= gain_keys:
                continue
            sc = load_full_scenario(task, name, overrides={"duration": T, **keys})
            out = run_full(sc)
            s = out.summary
            r = out.result
            xy = np.column_stack([r.column("x"), r.column("y")])
            rows.append([task, name, label, s["end_reason"] if s["fell"] else "ran",
                         _goal(task, s, s["fell"]), s["final_lean_error"],
                         s.get("time_to_goal"), s.get("final_distance_to_goal"),
                         _xy_distance(t_d, xy_d, r.column("t"), xy)])
    return rows


#: reference limits of the model-following loop swept by :func:`inner_loop_sweep`
SWEEP_YAW_RATE: tuple[float, ...] = (0.4, 0.5, 0.7, 1.0, 1.5)
SWEEP_YAW_ACCEL: tuple[float, ...] = (1.0, 3.0, 10.0)
SWEEP_HEADERS = ["yaw_rate_max [rad/s]", "yaw_accel_max [rad/s^2]", "law", "end", "goal",
                 "time to goal [s]", "max |tau_t| [N m]", "max |beta_a| [rad]",
                 "max |β−π/2| [rad]"]


def inner_loop_sweep(duration: float = 40.0) -> list[list]:
    """The improved position and line laws through the model-following loop from the
    paper's starts, over the yaw-rate and yaw-slew limits of its references."""
    from .run import load_full_scenario, run_full

    rows = []
    for yr in SWEEP_YAW_RATE:
        for ya in SWEEP_YAW_ACCEL:
            for task in ("position", "line"):
                sc = load_full_scenario(task, "improved", overrides={
                    "duration": duration, "inner_loop": "model", "yaw_rate_max": yr,
                    "yaw_accel_max": ya})
                s = run_full(sc).summary
                rows.append([yr, ya, f"{task}/improved", s["end_reason"] if s["fell"] else "ran",
                             _goal(task, s, s["fell"]), s.get("time_to_goal"),
                             s["max_abs_tau_t"], s["max_abs_tilt"], s["max_abs_lean_error"]])
    return rows


def standstill_roa(quick: bool = False) -> tuple[list[float], list[list]]:
    """Largest initial lean from which each standstill law settles (|beta - pi/2| < 0.01
    rad after 10 s, no end of run), against the flywheel's momentum h."""
    from ..control import get_controller
    from .control import lqr_gain
    from .robot import build_full_robot, initial_state
    from .run import simulate_full

    base = FullParams()
    leans = list(np.round(np.arange(0.05, 0.91 if not quick else 0.61, 0.05), 2))
    rows = []
    factors = (0.5, 1.0, 2.0, 4.0) if not quick else (0.5, 1.0, 2.0)
    for f in factors:
        fp = base.replace(flywheel_rate=base.flywheel_rate * f)
        K = lqr_gain(fp)
        row = [fp.h, fp.h / math.sqrt(fp.m * fp.g * fp.R * fp.A_prime)]
        for law in ("lqr", "nonlinear"):
            rb = build_full_robot(fp, law, K=K)
            s0 = initial_state(fp, np.array([[0, 0, 0, math.pi / 2 + e, 0, 0, 0, 0.0]
                                             for e in leans]))
            r = simulate_full(get_controller("stand", law), rb, s0,
                              ctrl_params=fp.disk_params().as_array(), duration=10.0,
                              record_period=None)
            ok = (r.status == 0) & (np.abs(r.final_state[:, 3] - math.pi / 2) < 0.01)
            # the region is the largest e with every smaller one settling too
            best = 0.0
            for e, good in zip(leans, ok, strict=True):
                if not good:
                    break
                best = e
            why = "" if ok.all() else r.reason[int(np.argmin(ok))]
            row += [best, why]
        rows.append(row)
    return leans, rows


def standstill_roa_map(fp: FullParams | None = None, quick: bool = False) -> dict:
    """Region of attraction of each standstill law on a grid of initial lean error and
    lean rate (other states at rest): True where the run settles (|beta - pi/2| < 0.01 rad
    after 10 s, no end of run)."""
    from ..control import get_controller
    from .control import lqr_gain
    from .robot import build_full_robot, initial_state
    from .run import simulate_full

    fp = fp or FullParams()
    n = 9 if quick else 17
    leans = np.linspace(-0.8, 0.8, n)
    rates = np.linspace(-3.0, 3.0, n)
    E, B = np.meshgrid(leans, rates, indexing="ij")
    s8 = np.zeros((E.size, 8))
    s8[:, 3] = math.pi / 2 + E.ravel()
    s8[:, 6] = B.ravel()
    K = lqr_gain(fp)
    out = {"leans": leans, "rates": rates}
    for law in ("lqr", "nonlinear"):
        rb = build_full_robot(fp, law, K=K)
        r = simulate_full(get_controller("stand", law), rb, initial_state(fp, s8),
                          ctrl_params=fp.disk_params().as_array(), duration=10.0,
                          record_period=None)
        ok = (r.status == 0) & (np.abs(r.final_state[:, 3] - math.pi / 2) < 0.01)
        out[law] = ok.reshape(E.shape)
    return out


def _roa_figure(m: dict, path):
    from ..studies import figures as plots  # sets the Agg backend first

    plt = plots.plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 4), sharey=True)
    for ax, law in zip(axes, ("lqr", "nonlinear"), strict=True):
        ax.imshow(m[law].T, origin="lower", aspect="auto", cmap="Greens", vmin=0, vmax=1.4,
                  extent=(m["leans"][0], m["leans"][-1], m["rates"][0], m["rates"][-1]))
        ax.set_title(f"stand / {law}: settles (green)")
        ax.set_xlabel("β(0) − π/2 [rad]")
    axes[0].set_ylabel("β̇(0) [rad/s]")
    return plots.save(fig, path)


# ------------------------------------------------------------------ goal-reach map
#: starts of the goal-reach map: heading change [rad] and sideways offset [m] from the
#: paper's start (position: across the start-goal line; line: across the line)
REACH_HEADINGS: tuple[float, ...] = (-0.5, -0.25, 0.0, 0.25, 0.5)
REACH_OFFSETS: tuple[float, ...] = (-0.5, 0.0, 0.5)
REACH_TASKS: tuple[str, ...] = ("position", "line")
#: ``--reach --far``: starts further out, at the default limits and at 1 rad/s
REACH_FAR_HEADINGS: tuple[float, ...] = (-1.0, -0.75, 0.0, 0.75, 1.0)
REACH_FAR_OFFSETS: tuple[float, ...] = (-1.0, 0.0, 1.0)
REACH_FAR_SETTINGS: tuple[tuple[float, float], ...] = ((0.5, 10.0), (1.0, 10.0))
#: outputs of the full robot whose extremes the map records (with their limits)
_REACH_SIGNALS = ("tau_t", "beta_a", "beta_a_dot", "tau_d", "friction_use", "normal_force")


def reach_starts(task: str, s0: np.ndarray, ref: np.ndarray,
                 headings=REACH_HEADINGS, offsets=REACH_OFFSETS) -> tuple[np.ndarray, list]:
    """The disk's 8-state starts of the goal-reach map around the paper's start ``s0``:
    heading ``alpha0 + dh``, contact point moved by ``off`` across the start-goal line
    (position) or the line (line). Returns the starts (n, 8) and their (dh, off)."""
    s0 = np.asarray(s0, dtype=float)[:8]
    if task == "position":
        d = np.array([ref[0] - s0[0], ref[1] - s0[1]])
    else:
        d = np.array([ref[2] - ref[0], ref[3] - ref[1]])
    d = d / np.hypot(*d)
    nrm = np.array([-d[1], d[0]])
    out, keys = [], []
    for off in offsets:
        for dh in headings:
            s = s0.copy()
            s[0:2] += off * nrm
            s[2] += dh
            out.append(s)
            keys.append((dh, off))
    return np.array(out), keys


def reach_map(settings: tuple[tuple[float, float], ...] | None = None, *,
              tasks: tuple[str, ...] = REACH_TASKS, headings=REACH_HEADINGS,
              offsets=REACH_OFFSETS, duration: float = 40.0, overrides: dict | None = None,
              disk: bool = True) -> list[dict]:
    """Goal reach of the improved laws on the full robot through the model-following loop,
    over starts around the paper's (:func:`reach_starts`) and the loop's reference limits
    ``settings`` ((yaw_rate_max, yaw_accel_max) pairs; default the sweep's 15). Each run
    stops at its goal. One dict per run: task, setting, start, reached, time, how it
    ended and the extremes of the tilt and drive signals; with ``disk``, the disk's run
    from the same start (``robot = "disk"``, setting None)."""
    from ..engine.simulate import simulate_batch
    from ..scenario import engine_kwargs, load_scenario
    from ..tasks.base import GOAL_TOLERANCE
    from .robot import OUTPUT_NAMES, build_full_robot, initial_state
    from .run import full_result, load_full_scenario

    if settings is None:
        settings = tuple((yr, ya) for yr in SWEEP_YAW_RATE for ya in SWEEP_YAW_ACCEL)
    dp = FullParams().disk_params().model_dump()
    rows: list[dict] = []
    for task in tasks:
        sc = load_full_scenario(task, "improved", overrides={
            "duration": duration, "inner_loop": "model", **(overrides or {})})
        f = sc.full
        s8, keys = reach_starts(task, sc.s0, sc.ref, headings, offsets)
        if disk:
            dsc = load_scenario(task, "improved", overrides={"duration": duration, **dp})
            b = simulate_batch(dsc.controller, s8, engine="numba", stop_at_goal=True,
                               record_period=None, **engine_kwargs(dsc))
            for i, (dh, off) in enumerate(keys):
                rows.append({"task": task, "robot": "disk", "setting": None, "dh": dh,
                             "off": off, "reached": b.reason[i] == "goal",
                             "time": _finite(b.time_to_goal[i]), "end": b.reason[i]})
        runs = []
        hps = []
        for yr, ya in settings:
            p = f.params.replace(yaw_rate_max=yr, yaw_accel_max=ya)
            rb = build_full_robot(p, f.onboard, kind=sc.controller.plant, h_comp=f.h_comp,
                                  K=f.K, gamma_ref=float(sc.s0[4]),
                                  period=sc.sim.control_period, schedule=f.schedule)
            for k in keys:
                runs.append(((yr, ya), k))
                hps.append(rb.hp)
        s_full = initial_state(f.params, np.tile(s8, (len(settings), 1)))
        b = simulate_batch(
            sc.controller, s_full, engine="numba", plant_params=sc.params.as_array(),
            robot=rb, hw_params=np.array(hps), gains=sc.controller.gain_vector(sc.gains),
            ref=sc.ref, duration=duration, control_period=sc.sim.control_period,
            max_step=sc.sim.max_step, beta_min=sc.sim.beta_min, distance=sc.task.distance,
            goal_tolerance=float(sc.values.get("goal_tolerance") or GOAL_TOLERANCE),
            stop_at_goal=True, record_period=None)
        r = full_result(b)
        omin, omax = b.output_min, b.output_max
        for i, (setting, (dh, off)) in enumerate(runs):
            row = {"task": task, "robot": "full", "setting": setting, "dh": dh, "off": off,
                   "reached": r.reason[i] == "goal", "time": _finite(r.t_end[i])
                   if r.reason[i] == "goal" else None, "end": r.reason[i]}
            for nme in _REACH_SIGNALS:
                j = OUTPUT_NAMES.index(nme)
                row[nme] = float(omin[i, j]) if nme == "normal_force" else \
                    float(max(abs(omin[i, j]), abs(omax[i, j])))
            rows.append(row)
    return rows


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None



def reach_report(rows: list[dict]) -> str:
    """Markdown summary of :func:`reach_map`: per setting the starts from which each
    improved goal is reached (of the map's), both, and both from the paper's start; the
    disk's reach on the same starts; how the misses end and the extremes of the tilt
    torque, tilt, tilt rate, drive torque, friction use and normal force over the runs."""
    n_starts = len({(r["dh"], r["off"]) for r in rows})
    sig = ("tau_t", "beta_a", "beta_a_dot", "tau_d", "friction_use")

    def reached(rs, task):
        return {(r["dh"], r["off"]) for r in rs if r["reached"] and r["task"] == task}

    out = ["| robot / setting (yaw_rate_max, yaw_accel_max) | position reached | line "
           "reached | both | both, paper's start | misses end by | max tau_t [N m] | "
           "max beta_a [rad] | max beta_a_dot [rad/s] | max tau_d [N m] | max friction "
           "use | min normal force [N] |", "|" + "---|" * 12]
    groups = [("disk", [r for r in rows if r["robot"] == "disk"])]
    for r in rows:
        if r["robot"] == "full" and all(g[0] != r["setting"] for g in groups):
            groups.append((r["setting"], [q for q in rows if q["robot"] == "full"
                                          and q["setting"] == r["setting"]]))
    total = every = paper = 0
    for st, rs in groups:
        if not rs:
            continue
        pos, lin = reached(rs, "position"), reached(rs, "line")
        both = pos & lin
        label = "disk" if st == "disk" else f"full ({st[0]:g}, {st[1]:g})"
        cells = [label, f"{len(pos)}/{n_starts}", f"{len(lin)}/{n_starts}",
                 f"{len(both)}/{n_starts}", "yes" if (0.0, 0.0) in both else "no"]
        if st == "disk":
            cells += [""] * 7
        else:
            total += len(both)
            every += len(both) == n_starts
            paper += (0.0, 0.0) in both
            ends: dict[str, int] = {}
            for r in rs:
                if not r["reached"]:
                    e = "no goal in time" if r["end"] == "running" else str(r["end"])
                    ends[e] = ends.get(e, 0) + 1
            cells.append(", ".join(f"{k} {v}" for k, v in sorted(ends.items())))
            cells += [f"{max(r[k] for r in rs):.3g}" for k in sig]
            cells.append(f"{min(r['normal_force'] for r in rs):.3g}")
        out.append("| " + " | ".join(cells) + " |")
    n_set = len(groups) - 1
    out += ["", f"both goals reached: {total} of {n_set * n_starts} (setting, start) pairs; "
                f"from every start in {every} of {n_set} settings; from the paper's start in "
                f"{paper} of {n_set} settings"]
    return "\n".join(out)


START_HEADERS = ["task", "controller", "robot", "end", "goal", "final β−π/2 [rad]",
                 "time to goal [s]", "final distance [m]", "max path distance from disk [m]"]
ROA_HEADERS = ["h [N m s]", "h / sqrt(m g R A')", "LQR: largest lean [rad]", "LQR stops by",
               "nonlinear: largest lean [rad]", "nonlinear stops by"]


def full_robot_section(out=None, quick: bool = False, progress=None) -> Section:
    """Report section "the simplified model vs the full robot"."""
    sec = Section("The simplified model vs the full robot")
    rows = compare_starts(quick)
    if progress:
        progress()
    leans, roa = standstill_roa(quick)
    if progress:
        progress()
    p = FullParams()
    sec.text(
        "The full robot (docs/full-robot.md): wheel, pendulum mechanism and tilting "
        f"flywheel, {p.m:g} kg in all, flywheel momentum h = {p.h:g} N m s. The disk laws "
        "drive it through an inner loop: `direct` realises the steering torque u1 by the "
        "tilt's gyroscopic reaction -h beta_a_dot cos(beta_a) and u2 (or the rate loops) by "
        "the drive; `track` is the gain-scheduled balance-and-steer loop (LQR about upright "
        "rolling, slew- and rate-limited references) on the law's commands, the law seeing "
        "the robot's lean; `model` (the default) is model following: the law closes its "
        "lean loop on a reference disk advanced under its commands (eq. 18 or eq. 1), and "
        "the balance-and-steer loop realises that disk's yaw and wheel rates; `+ h` gives "
        "the laws gamma_dot + h / (Iz + m R^2) in place of gamma_dot. Same starts as the "
        "disk runs (the tasks' "
        "defaults, the paper's Figs. 8-13). Regenerate: `python -m gyrover.full.compare`.")
    sec.table(START_HEADERS, rows)
    by = {(r[0], r[1], r[2]): r for r in rows}
    reached = [f"{task}/{name}" for task, name in CASES
               if by.get((task, name, "full, model"), [None] * 5)[4] == "yes"]
    disk_ok = [f"{task}/{name}" for task, name in CASES if by[(task, name, "disk")][4] == "yes"]
    sec.text(
        "Goal reached on the disk: " + (", ".join(disk_ok) or "none") + "; on the full "
        "robot through model following: " + (", ".join(reached) or "none") + ". Why the "
        "other loops miss and what model following cannot realise (the yaw-rate limit, the "
        "robot's own lean): docs/full-robot.md. The model loop shapes its references to "
        "what the tilt loop can realise: where the yaw reference falls short of the law's "
        "command the wheel rate is cut so that the path keeps the commanded curvature "
        "(curvature_hold), and the yaw reference stays within yaw_tilt_share "
        "tilt_torque_max / h; the goal reach of the improved laws over starts around the "
        "paper's and over the loop's yaw limits, with and without the shaping, is mapped by "
        "`python -m gyrover.full.compare --reach` (docs/full-robot.md).")
    sec.text(
        "Standstill balance (task `stand`): the largest initial lean (rates zero) from "
        f"which the LQR and the nonlinear law settle (|beta - pi/2| < 0.01 rad after 10 s, "
        f"leans tried {leans[0]:g}..{leans[-1]:g} rad), against the flywheel momentum; "
        "each LQR is designed for its h.")
    sec.table(ROA_HEADERS, roa)
    if out is not None:
        from pathlib import Path

        m = standstill_roa_map(quick=quick)
        f = _roa_figure(m, Path(out) / "full_stand_roa.png")
        sec.figure(f, "Standstill region of attraction of the LQR and the nonlinear law "
                      f"(h = {p.h:g} N m s): starts with lean error and lean rate, the rest "
                      f"at rest; settled: {int(m['lqr'].sum())} (LQR) and "
                      f"{int(m['nonlinear'].sum())} (nonlinear) of {m['lqr'].size}.")
    return sec


def _md(headers, rows) -> str:
    def f(v):
        if v is None:
            return "—"
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    out = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    out += ["| " + " | ".join(f(v) for v in r) + " |" for r in rows]
    return "\n".join(out)


def side_numbers() -> dict:
    """Figures quoted in docs/full-robot.md: the drive torque Prop. 1 needs on the default
    disk from the balance start, the standstill threshold of the default (pendulum-offset)
    bodies with the tilt locked (bisection on the eigenvalues), and the closed forms."""
    from ..run import run_scenario
    from ..scenario import load_scenario
    from .linearize import linearize_full

    out = {}
    for name in ("paper", "improved"):
        r = run_scenario(load_scenario("balance", name, overrides={"duration": 15.0})).result
        out[f"disk balance/{name}: max |u2| [N m]"] = float(np.abs(r["u2"]).max())
    p0 = FullParams(tilt_locked=True)

    def stable(h):
        sys_ = linearize_full(p0.replace(flywheel_rate=h / p0.Iz_f))
        return np.linalg.eigvals(sys_.A).real.max() < 1e-9

    lo, hi = 0.01, 3.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if stable(mid) else (mid, hi)
    out["standstill threshold h, default bodies, tilt locked [N m s]"] = hi
    out["sqrt(m g R A') [N m s]"] = math.sqrt(p0.m * p0.g * p0.R * p0.A_prime)
    out["sqrt(g (m R - m_i l_i - m_f l_f) A') [N m s]"] = math.sqrt(p0.mgl * p0.A_prime)
    out["pendulum bound (m_i l_i + m_f l_f) g [N m]"] = (p0.m_i * p0.l_i
                                                         + p0.m_f * p0.l_f) * p0.g
    # self-righting from the side (beta = 0.3 rad), static and reaction-impulse budgets
    b = 0.3
    moment = p0.mgl * math.cos(b)
    t_range = math.sqrt(2.0 * 2.0 * p0.tilt_max * p0.Ix_f / moment)
    impulse = moment * t_range
    J_lean = p0.A_prime + p0.m * p0.R**2
    out["side: gravity moment at beta = 0.3 [N m]"] = moment
    out["side: time for the gimbal (Ix_f) to cross its range at that torque [s]"] = t_range
    out["side: lean impulse of that reaction [N m s]"] = impulse
    out["side: lean inertia A' + m R^2 [kg m^2]"] = J_lean
    out["side: kinetic energy from the impulse [J]"] = impulse**2 / (2.0 * J_lean)
    out["side: potential energy to the upright [J]"] = p0.mgl * (1.0 - math.sin(b))
    out["side: yaw rate for a gyroscopic lean moment equal to gravity's [rad/s]"] = moment / p0.h
    out["tilt: largest yaw torque h tilt_rate_max [N m]"] = p0.h * p0.tilt_rate_max
    # steady turns of the balance-and-steer loop's design model, per unit yaw rate
    from .control import tracking_schedule
    from .robot import N_TRACK, SCHED_LO, SCHED_STEP

    sched = tracking_schedule(FullParams())
    for om in (0.0, 6.0):
        k = int(round((om - SCHED_LO) / SCHED_STEP))
        out[f"steady turn at gamma_dot = {om:g}: lean per yaw rate [rad/(rad/s)]"] = \
            sched[k, 2 * N_TRACK]
        out[f"steady turn at gamma_dot = {om:g}: tilt torque per yaw rate [N m/(rad/s)]"] = \
            sched[k, 2 * N_TRACK + 4]
    # the disk the laws are designed on (eq. 18): lean per yaw rate J_m gamma_dot / G_m
    from ..model import reduced_coefficients_k

    Gm, _, Jm = reduced_coefficients_k(FullParams().disk_params().as_array())
    out["disk (eq. 18) at gamma_dot = 6: lean per yaw rate [rad/(rad/s)]"] = Jm * 6.0 / Gm
    out["tilt: yaw impulse over the range 2 h tilt_max [N m s]"] = 2 * p0.h * p0.tilt_max
    return out


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--numbers" in argv:
        for k, v in side_numbers().items():
            print(f"{k}: {v:.4g}")
        return 0
    if "--sweep" in argv:
        print(_md(SWEEP_HEADERS, inner_loop_sweep()))
        return 0
    if "--reach" in argv:
        # KEY=VALUE words after --reach: full-robot scenario keys for every run
        ov = {k: float(v) for k, v in (a.split("=", 1) for a in argv if "=" in a)}
        far = {"settings": REACH_FAR_SETTINGS, "headings": REACH_FAR_HEADINGS,
               "offsets": REACH_FAR_OFFSETS} if "--far" in argv else {}
        print(reach_report(reach_map(overrides=ov, **far)))
        return 0
    quick = "--quick" in argv
    print(_md(START_HEADERS, compare_starts(quick)))
    print()
    leans, roa = standstill_roa(quick)
    print(_md(ROA_HEADERS, roa))
    if "--map" in argv:
        m = standstill_roa_map(quick=quick)
        print()
        print(f"standstill ROA map (lean x lean rate, {m['lqr'].size} starts): settled "
              f"{int(m['lqr'].sum())} (lqr), {int(m['nonlinear'].sum())} (nonlinear)")
        out = argv[argv.index("--map") + 1] if len(argv) > argv.index("--map") + 1 else None
        if out:
            print(f"figure: {_roa_figure(m, out)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
