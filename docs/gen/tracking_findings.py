"""Generators of docs/tracking-findings.md: the measurements of the published tracking laws.

Each public function returns the markdown of one generated block. The runs behind them
are cached per part (``functools.cache``), so a part shared by several blocks runs once.
The random starts are drawn by the one start sampler (``_common.starts``, through
:func:`gyrover.studies.sampling.uniform_box`); the runs are those of the script that first
produced the file (it was pasted in the markdown); the engine is the compiled one
(``engine="numba"``).
"""

from __future__ import annotations

import time
from functools import cache

import numpy as np

from gyrover._jit import kernel
from gyrover.control import geometry as geo
from gyrover.control import route as rt
from gyrover.control.base import Controller
from gyrover.control.line import PaperLineGains, _paper_terms
from gyrover.control.position import sat_k, sgn_k, step_k
from gyrover.control.registry import get_controller
from gyrover.elementary import cos_k, sin_k
from gyrover.model import reduced_coefficients_k
from gyrover.params import Params
from gyrover.sim import simulate_batch
from gyrover.tasks import GOAL_TOLERANCE
from gyrover.tasks.line import line_distance_k
from gyrover.tasks.route import route_distance_k

from ._common import GOAL, HALF_PI, PP, f, g2, mismatch, para, run, starts, stats, table

_ELAPSED: dict[str, float] = {}


def _timed(fn):
    """Cache ``fn`` and record its wall-clock time (for the (wall clock) line)."""
    cached = cache(fn)

    def wrapper(*a):
        t = time.perf_counter()
        out = cached(*a)
        _ELAPSED.setdefault(fn.__name__ + repr(a), time.perf_counter() - t)
        return out

    wrapper.__name__ = fn.__name__
    return wrapper


# ---------------------------------------------------------------- setup
def setup_coefficients() -> str:
    """G_m, I_m, J_m of eq. (6) for the default parameters."""
    P = Params()
    return (f"- **Parameters**: the default `Params` (m = {P.m:g} kg, R = {P.R:g} m, thin disk). "
            f"Then G_m = {P.Gm:.1f} s^-2, I_m = {P.Im:.1f}\n  and J_m = {P.Jm:.1f}.")


# ---------------------------------------------------------------- A
HEADS = [0.0, np.pi / 2, np.pi, -np.pi / 2, -2.2]
HEAD_NAMES = ["0", "pi/2", "pi", "-pi/2", "-2.2"]


@_timed
def _part_a():
    s0 = np.array([[3.0, 4.0, a, HALF_PI + lean, 0, 0, 0, 0] for a in HEADS
                   for lean in (0.0, 0.05)])
    r = run("position", "paper", s0)
    rt_ = run("position", "paper-tanh", s0)
    return s0, r, rt_


def table_a() -> str:
    """Part A: Prop. 2 from (3, 4), five headings, upright or leaning; Tanh falls."""
    s0, r, rt_ = _part_a()
    e0, _, psi0 = geo.polar_error_k(s0[:, 0], s0[:, 1], s0[:, 2], 0.0, 0.0)
    rows = []
    for i in range(len(s0)):
        h = HEAD_NAMES[i // 2] + (" (almost at the goal)" if i == 8 else "")
        rows.append([h,
                     f"{s0[i, 3] - HALF_PI:g}", "yes" if r.fell[i] else "no",
                     f(float(np.hypot(*r.final_state[i, :2])), 3),
                     f(float(e0[i] * abs(np.sin(psi0[i]))), 3)])
    reached = int(np.sum(~np.isnan(r.time_to_goal)))
    up = [i for i in range(len(s0)) if i % 2 == 0]
    lean = [i for i in range(len(s0)) if i % 2 == 1]
    up_fell = int(rt_.fell[up].sum())
    lean_t = ", ".join(f(float(rt_.t_fall[i]), 2) for i in lean if rt_.fell[i])
    text = table(["alpha0 [rad]", "lean0 [rad]", "fell", "final e [m]",
                  "e0 abs(sin(psi0)) [m]"], rows)
    ups = ("the five upright ones do not fall (they keep driving straight)" if up_fell == 0
           else f"{up_fell} of the five upright ones fall")
    nl = int(rt_.fell[lean].sum())
    leans = (("the five leaning ones fall" if nl == 5 else f"{nl} of the five leaning ones fall")
             + (f" at {lean_t} s." if lean_t else "."))
    return text + "\n\n" + para(
        f"{'None' if reached == 0 else reached} of the ten reach{'es' if reached == 0 else ''} "
        f"the goal (the start is 5 m away). The same starts under Tanh: {ups}; {leans}")


# ---------------------------------------------------------------- B, C, D
@_timed
def _part_b():
    s0 = starts(100, 2024, GOAL["position"])
    r = run("position", "paper", s0, rec=0.01)
    return s0, r


def part_b() -> str:
    """Part B: sliding on cos(psi) = 0, measured on the 100 random starts."""
    s0, r = _part_b()
    st = stats("position", r, s0)
    S, t = r.trajectory[:, :, 1:9], r.t
    e, _, psi = geo.polar_error_k(S[..., 0], S[..., 1], S[..., 2], 0.0, 0.0)
    late = t > 10.0
    frac = np.mean(np.abs(np.cos(psi[late])) < 0.02, axis=0)
    de = e[np.searchsorted(t, 10.0)] - e[-1]
    upr = np.abs(s0[:, 3] - HALF_PI) < 0.02
    e0, _, psi0 = geo.polar_error_k(s0[:, 0], s0[:, 1], s0[:, 2], 0.0, 0.0)
    fin = np.hypot(r.final_state[:, 0], r.final_state[:, 1])
    ug = r.trajectory[late, :, 10]
    reach = (f"{st['reached']} run{'s' if st['reached'] != 1 else ''} reach"
             f"{'es' if st['reached'] == 1 else ''} the goal"
             + (f", at {st['t_goal_median']:.1f} s" if st["reached"] == 1 else ""))
    return "\n".join([
        para(f"- {st['fell']} falls; {reach}. The median final distance is "
             f"{st['final_dist_median']:.2f} m, from a median start of {st['d0_median']:.2f} m.",
             "  "),
        f"- {int(np.sum(frac > 0.9))} of 100 runs spend more than 90% of t > 10 s within "
        f"abs(cos psi) < 0.02; the median is {100 * np.median(frac):.0f}%.",
        para(f"- From 10 s to 40 s, e falls by a median of {100 * np.median(de):.1f} cm. In "
             f"{int(np.sum(de > 0.1))} runs it falls by more than 0.1 m: these are plateaus "
             f"that end at most {e[-1][de > 0.1].max():.2f} m from the goal, where the "
             "chattering band of psi, about R abs(u_gamma) T / e wide, is wider."
             if np.any(de > 0.1) else
             f"- From 10 s to 40 s, e falls by a median of {100 * np.median(de):.1f} cm, and "
             "in no run by more than 0.1 m.", "  "),
        f"- After 10 s the mean of abs(u_gamma) is {np.mean(np.abs(ug)):.2f} rad/s, but the "
        f"median of abs(mean u_gamma) is {np.median(np.abs(ug.mean(0))):.3f} rad/s:",
        "  back and forth, with no net motion.",
        f"- For the {int(upr.sum())} starts with abs(lean0) < 0.02, the median of abs(final e - "
        f"e0 abs(sin(psi0))) is {np.median(np.abs(fin - e0 * np.abs(np.sin(psi0)))[upr]):.2f} m.",
    ])


#: The starts of part C: the first 8 of part B's (chosen by index, not by outcome).
C_IDX = list(range(8))
C_PERIODS = ((1e-3, "1 ms"), (2e-4, "0.2 ms"), (5e-5, "0.05 ms"))


@_timed
def _part_c():
    s0, _ = _part_b()
    return [run("position", "paper", s0[C_IDX], cp=cp) for cp, _ in C_PERIODS]


def table_c() -> str:
    """Part C: the final e of 8 starts at three control periods."""
    rows = [[label, ", ".join(f"{x:.3f}" for x in np.hypot(r.final_state[:, 0],
                                                            r.final_state[:, 1]))]
            for (_, label), r in zip(C_PERIODS, _part_c(), strict=True)]
    return table(["control period", "final e [m]"], rows)


D_GAINS = (({"k3": 2.1, "k4": 0.5}, "k3 = 2.1, k4 = 0.5"), ({}, "k3 = 2.5, k4 = 1 (default)"),
           ({"k3": 3.5, "k4": 2.0}, "k3 = 3.5, k4 = 2"),
           ({"k3": 6.0, "k4": 4.5, "alpha_dot_max": 8.0, "gamma_dot_max": 60.0},
            "k3 = 6, k4 = 4.5 (alpha_dot_max = 8, gamma_dot_max = 60)"))


@_timed
def _part_d():
    s0, r0 = _part_b()
    return [stats("position", r0 if not kw else run("position", "paper", s0, **kw), s0)
            for kw, _ in D_GAINS]


def table_d() -> str:
    """Part D: Prop. 2 with other gains on the 100 random starts."""
    rows = [[label, d["fell"], d["reached"], f(d.get("final_dist_median"), 2)]
            for (_, label), d in zip(D_GAINS, _part_d(), strict=True)]
    return table(["gains", "falls", "reached", "median final distance [m]"], rows)


# ---------------------------------------------------------------- E
E_K6 = (1.0, 10.0, 100.0, 1000.0)


@_timed
def _part_e():
    out = []
    for task in ("position", "line"):
        s0t = starts(100, 2024, GOAL[task])
        for k6 in E_K6:
            kw = {"k6": k6} if task == "position" else {"k6": k6, "k7": k6}
            r = run(task, "paper-tanh", s0t, rec=0.005, **kw)
            S = r.trajectory[:, :, 1:9]
            if task == "position":
                sw = np.cos(geo.polar_error_k(S[..., 0], S[..., 1], S[..., 2], 0.0, 0.0)[2])
            else:
                q = geo.line_error_k(S[..., 0], S[..., 1], S[..., 2], 0.0, 0.0, 5.0, 0.0)
                sw = np.sin(q[2] - S[..., 2]) * np.sin(q[2] - q[1])
            A = np.tanh(0.5 * k6 * sw) ** 2
            lean = np.abs(S[..., 3] - HALF_PI)
            fl = np.flatnonzero(r.fell)
            on = np.array([np.argmax(lean[:, i] > 0.2) for i in fl], dtype=int)
            d = stats(task, r, s0t)
            if len(fl):
                d["auth_median"] = float(np.median(A[on, fl]))
                d["auth_lt"] = int(np.sum(A[on, fl] < 0.05))
            out.append((task, k6, d))
    return out


def table_e() -> str:
    """Part E: Tanh falls and the lean authority at the onset of each fall."""
    rows = []
    for task, k6, d in _part_e():
        t = d.get("t_fall_median")
        auth = (f"{g2(d['auth_median'])} ({d['auth_lt']})" if "auth_median" in d else "-")
        rows.append([task, f"{k6:g}", d["fell"], "-" if t is None else f"{t:.2f}",
                     d["reached"], auth])
    top = {task: d["fell"] for task, k6, d in _part_e() if k6 == max(E_K6)}
    return table(["task", "k6 (= k7)", "falls /100", "median t_fall [s]", "reached",
                  "authority at the onset: median (runs < 0.05)"], rows) + "\n\n" + para(
        f"Even at k6 = {max(E_K6):g}, where Tanh is a sign function for all but abs(x) < "
        f"{2 / max(E_K6):g}, {top['position']} of 100 position runs and {top['line']} of 100 "
        "line runs fall.")


# ---------------------------------------------------------------- F
F_STARTS = ((-0.3, 0.0), (0.3, 0.5), (-0.5, 2.0))
F_ALPHA = {0.0: "0", 0.5: "0.5", 2.0: "2.0"}
F_LEANS = (0.0, 0.05, -0.1)


@_timed
def _part_f_fig6():
    s0 = np.array([[0.0, y, a, HALF_PI + lean, 0, 0, 0, 0] for (y, a) in F_STARTS
                   for lean in F_LEANS])
    return s0, run("line", "paper", s0), run("line", "paper-tanh", s0)


def table_f() -> str:
    """Part F: Prop. 3 from the Fig. 6 starts; the same starts under Tanh/Uanh."""
    s0, r, rt_ = _part_f_fig6()
    rows = []
    for i in range(len(s0)):
        fs = r.final_state[i]
        fell = f"**at {r.t_fall[i]:.2f} s**" if r.fell[i] else "no"
        rows.append([f"{s0[i, 1]:g}", F_ALPHA[float(s0[i, 2])], f"{s0[i, 3] - HALF_PI:g}", fell,
                     f(float(fs[0]), 3), f(abs(float(fs[1])), 4),
                     f(float(np.hypot(fs[0] - 5, fs[1])), 3)])
    ok = ~r.fell
    emax = float(np.abs(r.final_state[ok, 1]).max())
    dmin = float(np.hypot(r.final_state[ok, 0] - 5, r.final_state[ok, 1]).min())
    up = np.abs(s0[:, 3] - HALF_PI) < 1e-12
    moved = np.hypot(*(rt_.final_state[0, :2] - s0[0, :2]))
    lean_t = rt_.t_fall[~up & rt_.fell]
    text = table(["y0 [m]", "alpha0 [rad]", "lean0 [rad]", "fell", "final x [m]",
                  "final e [m]", "final d [m]"], rows)
    nu, nl = int(rt_.fell[up].sum()), int(rt_.fell[~up].sum())
    who = "Every run" if ok.all() else "Every run that does not fall"
    return text + "\n\n" + para(
        f"{who} is on the line (e < {1000 * emax:.1f} mm) and still at least {dmin:.2f} m from "
        "its end after 40 s. Under Tanh/Uanh, "
        + ("the three upright starts do not fall" if nu == 0
           else f"{nu} of the three upright starts fall")
        + ". The start heading along the line (alpha0 = 0) "
        + ("does not move at all" if moved < 1e-9 else f"moves {moved:.3g} m")
        + ": S = 0, so u_alpha = u_gamma = 0. "
        + ("The six leaning starts fall" if nl == 6 else f"{nl} of the six leaning starts fall")
        + (f" at {lean_t.min():.2f}-{lean_t.max():.2f} s." if len(lean_t) else "."))


@_timed
def _part_f_random():
    s0 = starts(100, 2024, GOAL["line"])
    return s0, run("line", "paper", s0, rec=0.01)


def part_f_random() -> str:
    """Part F: Prop. 3 on the 100 random starts (reaches the line, then slides on it)."""
    s0, r = _part_f_random()
    S, t = r.trajectory[:, :, 1:9], r.t
    q = geo.line_error_k(S[..., 0], S[..., 1], S[..., 2], 0.0, 0.0, 5.0, 0.0)
    e, d = q[4], q[5]
    hit = np.argmax(e < 0.01, axis=0)
    ok = ~r.fell
    along0 = np.abs(s0[:, 0] - 5.0)
    dd = (d[-1] - along0)[ok]
    on = ok & np.any(e < 0.01, axis=0)  # d at the first sample on the line, where there is one
    dh = d[hit, np.arange(len(s0))]
    late = t > 10.0
    st = stats("line", r, s0)
    return "\n".join([
        f"- {int(np.sum(np.any(e < 0.01, axis=0)))} of 100 reach the line (e < 0.01 m), after "
        f"a median of {np.median(t[hit]):.1f} s;",
        f"- over the last 30 s, the median run that does not fall spends\n  "
        f"{100 * np.median(np.mean(e[late] < 0.005, axis=0)[ok]):.0f}% of the time within "
        "5 mm of the line;",
        f"- the mean of abs(u_gamma) after 10 s is "
        f"{np.mean(np.abs(r.trajectory[late][:, ok, 10])):.2f} rad/s;",
        para(f"- d freezes where the robot reaches the line: from then to the end it changes by "
             f"a median of {100 * np.median(np.abs(d[-1] - dh)[on]):.1f} cm (p90 "
             f"{100 * np.percentile(np.abs(d[-1] - dh)[on], 90):.1f} cm). It is not the "
             "along-track distance of the start from P2: final d minus that distance has a "
             f"median of {1000 * np.median(dd):.0f} mm and a p10-p90 range of "
             f"{np.percentile(dd, 10):.2f} to {np.percentile(dd, 90):.2f} m;", "  "),
        f"- from 10 s to 40 s, d falls by a median of "
        f"{100 * np.median((d[np.searchsorted(t, 10.0)] - d[-1])[ok]):.1f} cm;",
        f"- {st['reached']} run{'s' if st['reached'] != 1 else ''} reach"
        f"{'es' if st['reached'] == 1 else ''} P2; {st['fell']} fall"
        f"{'s' if st['fell'] == 1 else ''}"
        + (f" ({'median ' if st['fell'] > 1 else ''}at {st['t_fall_median']:.0f} s)."
           if st["fell"] else "."),
    ])


@kernel
def law_uk_fixed(t, s, pc, g, ref, cs, u):
    """Prop. 3 with u_k of eq. (22) corrected to (2|sigma| + f1)/(J_m sin b k3)."""
    k3, k5 = g[0], g[1]
    S, sig, p = _paper_terms(s, ref[0], ref[1], ref[2], ref[3])
    Gm, Im, Jm = reduced_coefficients_k(pc)
    cb, sb = cos_k(s[3]), sin_k(s[3])
    f1 = np.abs(Gm * cb + Im * cb * sb * k3 * k3)
    uk = (2.0 * np.abs(sig) + f1) / (Jm * sb * k3)  # instead of |2 sigma + f1|
    sw = sgn_k(S)
    u[0] = sat_k(-k3 * sw * sgn_k(sig), g[2])
    u[1] = sat_k(-(k5 * step_k(p * sw) + uk) * sw, g[3])


@_timed
def _part_ukfix():
    paper = get_controller("line", "paper")
    fixed = Controller(task="line", name="uk-fixed", plant="velocity", gains=PaperLineGains,
                       law=law_uk_fixed, init=paper.init)
    s0 = np.vstack([starts(100, 2024, GOAL["line"]), [[0.0, 0.3, 0.5, HALF_PI, 0, 0, 0, 0]]])
    out = []
    for c in (paper, fixed):
        r = simulate_batch(c, s0, engine="numba", plant_params=PP, gains=c.gain_vector(),
                           ref=np.array([0, 0, 5.0, 0]), duration=40.0, control_period=1e-3,
                           distance=line_distance_k)
        dfin = np.hypot(r.final_state[:, 0] - 5.0, r.final_state[:, 1])
        out.append((int(r.fell.sum()), bool(r.fell[-1]), int(np.sum(~np.isnan(r.time_to_goal))),
                    float(np.median(dfin[~r.fell]))))
    return len(s0), out


def table_ukfix() -> str:
    """Part F: u_k as printed and corrected, on the 100 random starts plus the Fig. 6 start."""
    n, out = _part_ukfix()
    rows = [[label, f"{fell} of {n}", "falls" if f6 else "does not fall", reached, f"{d:.2f}"]
            for label, (fell, f6, reached, d) in zip(("as printed", "corrected"), out, strict=True)]
    return table(["u_k", "falls (100 random + the Fig. 6 start)", "the Fig. 6 start", "reached",
                  "median final d [m]"], rows)


F_GAINS = (({"k3": 2.1, "k5": 2.0}, "k3 = 2.1, k5 = 2"), ({}, "k3 = 2.5, k5 = 5 (default)"),
           ({"k3": 3.5, "k5": 10.0}, "k3 = 3.5, k5 = 10"),
           ({"k3": 6.0, "k5": 15.0, "alpha_dot_max": 8.0}, "k3 = 6, k5 = 15 (alpha_dot_max = 8)"))


@_timed
def _part_f_gains():
    s0, r0 = _part_f_random()
    return [stats("line", r0 if not kw else run("line", "paper", s0, **kw), s0)
            for kw, _ in F_GAINS]


def table_f_gains() -> str:
    """Part F: Prop. 3 with other gains on the 100 random starts."""
    rows = [[label, d["fell"], d["reached"], f(d.get("final_dist_median"), 2)]
            for (_, label), d in zip(F_GAINS, _part_f_gains(), strict=True)]
    return table(["gains", "falls", "reached", "median final d [m]"], rows)


# ---------------------------------------------------------------- G
@_timed
def _part_g():
    c = get_controller("route", "paper")
    ref = rt.route_ref(rt.parse_waypoints(rt.DEFAULT_WAYPOINTS))
    return simulate_batch(c, np.array([[0.0, -0.3, 0.0, HALF_PI, 0, 0, 0, 0]]), engine="numba",
                          plant_params=PP, ref=ref, duration=40.0, control_period=1e-3,
                          distance=route_distance_k)


def part_g() -> str:
    """Part G: the published route law on the default route."""
    r = _part_g()
    x, y = r.final_state[0, :2]
    how = (f"falls at {r.t_fall[0]:.2f} s" if r.fell[0] else
           "reaches the first segment's line and ends the 40 s" if abs(y) < 0.01 else
           "ends the 40 s")
    w1 = float(np.hypot(4 - x, y))
    sw = get_controller("route", "paper").gains().switch_radius
    return para(
        f"`route/paper` runs Prop. 3 on the current segment and switches within {sw:g} m of its "
        f"end. On the default route {rt.DEFAULT_WAYPOINTS}, started from (0, -0.3) upright, "
        f"it {how} at ({x:.3f}, {abs(y) if abs(y) < 5e-4 else y:.3f}), {w1:.2f} m from "
        "W1 = (4, 0)" + (", so it never switches segment" if w1 > sw else "")
        + ("" if np.isnan(r.time_to_goal[0]) else ", and reaches the last point"))


# ---------------------------------------------------------------- H
H_SEEDS = (2, 3, 4)
H_FAMILIES = (("lean0 within 0.3, beta_dot0 within 1 rad/s", dict(lean=0.3, bdot=1.0)),
              ("8-20 m", dict(dmin=8.0, dmax=20.0)), ("0.05-1 m", dict(dmin=0.05, dmax=1.0)))


#: Base seed of the controller-model mismatch of table H (channels 0-2; the starts use 11).
H_MISMATCH_SEED = 12


@_timed
def _part_h(task: str):
    rows = []
    for seed in H_SEEDS:
        s0 = starts(200, seed, GOAL[task])
        rows.append((f"{task}, seed {seed} (200)", stats(task, run(task, "improved", s0), s0)))
    return rows


@_timed
def _part_h_more(task: str):
    rows = []
    for label, kw in H_FAMILIES:
        s0 = starts(100, 11, GOAL[task], **kw)
        rows.append((f"{task}, {label} (100)", stats(task, run(task, "improved", s0), s0)))
    s0 = starts(100, 11, GOAL[task])
    for cp in (0.01, 0.02):
        rows.append((f"{task}, control period {1000 * cp:g} ms (100)",
                     stats(task, run(task, "improved", s0, cp=cp), s0)))
    rows.append((f"{task}, ±10% m, R, Ix mismatch in the controller (100)",
                 stats(task, run(task, "improved", s0,
                                 ctrl_params=mismatch(100, H_MISMATCH_SEED)), s0)))
    return rows


def table_h() -> str:
    """Part H: the improved laws on random starts, other families, periods and mismatch."""
    rows = [[label, d["fell"], d["reached"],
             f"{f(d.get('t_goal_median'), 2)} / {f(d.get('t_goal_max'), 2)}",
             f(d["max_lean"], 3)]
            for part in (_part_h, _part_h_more) for task in ("position", "line")
            for label, d in part(task)]
    return table(["task, starts", "fell", "reached", "median / max time to goal [s]",
                  "max lean [rad]"], rows)


@_timed
def _part_h_after(task: str, planned: bool = True):
    s0 = starts(200, 5, GOAL[task])
    r = run(task, "improved", s0, rec=0.02, **({} if planned else {"turn_planning": False}))
    tr, t = r.trajectory, r.t
    g = GOAL[task]
    d = np.hypot(tr[:, :, 1] - g[0], tr[:, :, 2] - g[1])
    out = dict(fell=int(r.fell.sum()), reached=int(np.sum(~np.isnan(r.time_to_goal))),
               after=float(max(d[t >= r.time_to_goal[i], i].max() for i in range(len(s0))
                               if not np.isnan(r.time_to_goal[i]))),
               not_back=int(np.sum(d[t >= 30.0].min(axis=0) > GOAL_TOLERANCE)),
               ua=float(np.abs(tr[:, :, 9]).max()), ug=float(np.abs(tr[:, :, 10]).max()))
    if task == "line":
        q = geo.line_error_k(tr[:, :, 1], tr[:, :, 2], tr[:, :, 3], 0.0, 0.0, 5.0, 0.0)
        worst = np.array([q[4][(t <= r.time_to_goal[i]) & (d[:, i] < 0.5), i].max()
                          for i in range(len(s0))])
        room = (s0[:, 0] - 5.0) < -3.0
        out["room"] = (int(room.sum()), float(np.median(worst[room])), float(worst[room].max()))
        out["other"] = (int((~room).sum()), float(np.median(worst[~room])),
                        float(worst[~room].max()))
    return out


def part_h_after() -> str:
    """Part H: after the goal (seed 5), and the line's cross-track error before P2."""
    p, ln = _part_h_after("position"), _part_h_after("line")
    back = p["not_back"] + ln["not_back"]
    text = "\n".join([
        "After the goal (seed 5, 200 starts per task, both tasks):",
        "",
        f"- the robot is never more than {max(p['after'], ln['after']):.2f} m from the goal;",
        "- " + ("every run passes" if back == 0 else f"all but {back} runs pass")
        + f" within {GOAL_TOLERANCE:g} m of the goal again in the last 10 s;",
        f"- max abs(u_alpha) is {max(p['ua'], ln['ua']):.1f} rad/s (the limit, in brief "
        "transients);",
        f"- max abs(u_gamma) is {max(p['ug'], ln['ug']):.2f} rad/s.",
        "",
        "Line task, cross-track error over the last 0.5 m before P2 is first reached:",
        "",
        "",
    ])
    rows = [[f"more than 3 m before P2 ({ln['room'][0]} runs)", f"{ln['room'][1]:.3f}",
             f"{ln['room'][2]:.3f}"],
            [f"the others ({ln['other'][0]} runs)", f"{ln['other'][1]:.3f}",
             f"{ln['other'][2]:.2f}"]]
    return text + table(["starts", "median [m]", "max [m]"], rows)


# ---------------------------------------------------------------- I
ROUTES = ["0,0;4,0;4,4;0,4", "0,0;3,0;3,3;6,3;6,6", "0,0;2,0;2,-2;4,-2;4,0;6,0",
          "1,1;5,1;5,-3;1,-3;1,0"]


@_timed
def _part_i():
    refs = np.array([rt.route_ref(rt.parse_waypoints(w)) for w in ROUTES])
    s0 = np.array([[0, -0.3, 0, HALF_PI, 0, 0, 0, 0],
                   [0, 0.3, 0.3, HALF_PI + 0.05, 0, 0, 0, 0],
                   [-0.5, 0.2, -0.5, HALF_PI - 0.05, 0, 0, 0, 0],
                   [1.0, 0.7, 1.0, HALF_PI, 0, 0, 0, 0]])
    c = get_controller("route", "improved")
    out = {}
    for sd in (0.0, 0.5):
        r = simulate_batch(c, s0, engine="numba", plant_params=PP,
                           gains=c.gain_vector(c.gains(switch_distance=sd)), ref=refs,
                           duration=40.0, control_period=1e-3, distance=route_distance_k,
                           record_period=0.01)
        tr, t = r.trajectory, r.t
        rows = []
        for i in range(len(ROUTES)):
            W = rt.waypoints_of(refs[i])
            xy = tr[:, i, 1:3]
            upto = t <= r.time_to_goal[i] if not np.isnan(r.time_to_goal[i]) else t >= 0
            dev = max(rt.distance_to_polyline(q, W) for q in xy[upto & (t > 3.0)])
            dW = [float(np.hypot(xy[upto, 0] - q[0], xy[upto, 1] - q[1]).min()) for q in W[1:-1]]
            rows.append((bool(r.fell[i]), float(r.time_to_goal[i]), float(dev), dW))
        out[sd] = rows
    return out


def table_i() -> str:
    """Part I: the improved route law on four routes, switch_distance 0 and 0.5 m."""
    out = _part_i()
    rows = [[w.replace(";", " "), "0", f(t, 2), f"{dev:.3f}", ", ".join(f"{x:.3f}" for x in dW)]
            for w, (_, t, dev, dW) in zip(ROUTES, out[0.0], strict=True)]
    half = out[0.5]
    inner = [x for row in half for x in row[3]]
    rows.append(["the same four", "0.5", ", ".join(f(r[1], 2) for r in half),
                 ", ".join(f"{r[2]:.3f}" for r in half), f"{min(inner):.2f}-{max(inner):.2f}"])
    falls = sum(r[0] for sd in out for r in out[sd])
    return table(["route", "switch_distance [m]", "time to the last point [s]",
                  "max distance from the polyline after 3 s [m]",
                  "closest pass of the inner waypoints [m]"], rows) + (
        "\n\nNone falls." if falls == 0 else f"\n\n{falls} of the 8 runs fall.")


# ---------------------------------------------------------------- summary
def summary() -> str:
    """The summary table: one row per law, from parts A-I."""
    _, ra, rta = _part_a()
    sb = stats("position", _part_b()[1], _part_b()[0])
    e = {(t, k6): d for t, k6, d in _part_e()}
    s0f, rf, rtf = _part_f_fig6()
    sf = stats("line", _part_f_random()[1], _part_f_random()[0])
    rg = _part_g()
    lean_a = np.arange(len(ra.fell)) % 2 == 1
    lean_f = np.abs(s0f[:, 3] - HALF_PI) > 1e-12
    h = [d for part in (_part_h, _part_h_more) for task in ("position", "line")
         for _, d in part(task)]
    hp, hl = _part_h_after("position"), _part_h_after("line")
    i_rows = [r for rows in _part_i().values() for r in rows]
    n_imp = sum(d["n"] for d in h) + 400 + len(i_rows)
    fell_imp = sum(d["fell"] for d in h) + hp["fell"] + hl["fell"] + sum(r[0] for r in i_rows)
    reached_imp = (sum(d["reached"] for d in h) + hp["reached"] + hl["reached"]
                   + sum(not np.isnan(r[1]) for r in i_rows))
    ep, el = e[("position", 10.0)], e[("line", 10.0)]
    t_fall_f = rf.t_fall[rf.fell]
    rows = [
        ["Prop. 2, Sgn (`position/paper`)",
         f"{sb['fell']}/100 random, {int(ra.fell.sum())}/10 from (3, 4)",
         f"{sb['reached']}/100 random, {int(np.sum(~np.isnan(ra.time_to_goal)))}/10 from (3, 4)",
         "It slides on the surface cos(psi) = 0, where e' = 0, and e freezes. The median final "
         f"distance is {sb['final_dist_median']:.2f} m, from a median start of "
         f"{sb['d0_median']:.2f} m. From an upright start the heading never turns towards the "
         "goal: e stalls at the closest approach of the initial heading line, e0 abs(sin(psi0))."],
        ["Prop. 2, Tanh (`position/paper-tanh`)",
         f"{ep['fell']}/100 random (median at {ep.get('t_fall_median', float('nan')):.1f} s), "
         f"{int(rta.fell[lean_a].sum())}/5 leaning from (3, 4)", f"{ep['reached']}/100",
         "The robot loses lean authority. u_alpha u_gamma carries Tanh(cos psi)^2, which "
         "vanishes on the same surface: the median is "
         f"{g2(ep.get('auth_median', float('nan')))} at the onset of the fall. Exactly upright "
         "starts keep an unstable equilibrium and drive straight."],
        ["Prop. 3, Sgn/Theta (`line/paper`)",
         f"{sf['fell']}/100 random"
         + (f" ({'median ' if sf['fell'] > 1 else ''}at {sf['t_fall_median']:.0f} s)"
            if sf["fell"] else "")
         + f"; {int(rf.fell.sum())}/9 Fig. 6 starts"
         + (f" (at {', '.join(f'{x:.1f}' for x in t_fall_f)} s)" if len(t_fall_f) else ""),
         f"{sf['reached']}/100 random, {int(np.sum(~np.isnan(rf.time_to_goal)))}/9 Fig. 6",
         "It reaches the line (part F) and then slides on it (e = 0), with u_gamma chattering "
         "about zero. d freezes where the robot reaches the line. The falls "
         "come from the eq. (22) slip in u_k."],
        ["Prop. 3, Tanh/Uanh (`line/paper-tanh`)",
         f"{el['fell']}/100 random (median at {el.get('t_fall_median', float('nan')):.1f} s), "
         f"{int(rtf.fell[lean_f].sum())}/6 leaning Fig. 6 starts", f"{el['reached']}/100",
         "The robot loses lean authority. A start heading along the line has S = 0, so u = 0: "
         "upright it stands still, and leaning it falls within about 1 s."],
        ["Prop. 3 per segment (`route/paper`)", f"{int(rg.fell[0])}/1",
         f"{int(np.sum(~np.isnan(rg.time_to_goal)))}/1",
         f"It stalls on the first segment at ({rg.final_state[0, 0]:.2f}, "
         f"{abs(rg.final_state[0, 1]):.2f}), "
         f"{np.hypot(4 - rg.final_state[0, 0], rg.final_state[0, 1]):.0f} m short of its end."],
        ["`improved` (position, line, route)", f"{fell_imp} in {n_imp:,} runs",
         f"all {n_imp:,}" if reached_imp == n_imp else f"{reached_imp:,} of {n_imp:,}",
         f"{1200 + 400:,} random starts (seeds 2-5, 200 per seed and task), "
         f"{n_imp - 1600 - len(i_rows):,} runs of other families, periods and mismatch, and "
         f"{len(i_rows)} route runs; see parts H and I."],
    ]
    return table(["law", "falls", "reaches the goal in 40 s", "what happens"], rows)


def run_time() -> str:
    """The wall-clock time of this file's runs (the only line allowed to change)."""
    for fn in (_part_a, _part_b, _part_c, _part_d, _part_e, _part_f_fig6, _part_f_random,
               _part_ukfix, _part_f_gains, _part_g, _part_i):
        fn()
    for task in ("position", "line"):
        _part_h(task)
        _part_h_more(task)
        _part_h_after(task)
    total = sum(_ELAPSED.values())
    return (f"On this run the measurements took {total / 60:.1f} min on the compiled engine "
            f"{WALL}.")


WALL = "(wall clock)"
