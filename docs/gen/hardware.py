"""Generators of docs/hardware.md: the measured observations (section "Observations")."""

from __future__ import annotations

from functools import cache

import numpy as np

from gyrover._rng import seed_for
from gyrover.scenario import engine_kwargs, load_scenario
from gyrover.sim import simulate_batch

from ._common import HALF_PI, g2, para, table

#: The generators of this module, by function name.
GENERATED: tuple[str, ...] = ("balance_table", "balance_improved", "position_table",
                              "line_sentence", "push_sentence")

N_SEEDS = 20
SEED = 2024


@cache
def case(task: str, controller: str, realism: str, **overrides) -> dict:
    """20 seeded runs (``seed_for(2024, 0..19)``) from the task's default start."""
    sc = load_scenario(task, controller, overrides={"realism": realism, **overrides})
    kw = engine_kwargs(sc)
    s0 = np.tile(sc.s0, (N_SEEDS, 1))
    r = simulate_batch(sc.controller, s0, engine="numba", seeds=seed_for(SEED, np.arange(N_SEEDS)),
                       **kw)
    up = ~r.fell
    return dict(fell=int(r.fell.sum()), t_fall=float(np.median(r.t_fall[r.fell]))
                if r.fell.any() else None,
                lean=float(np.median(np.abs(r.final_state[up, 3] - HALF_PI))) if up.any()
                else None,
                alpha_dot=float(np.median(np.abs(r.final_state[up, 5]))) if up.any() else None,
                gamma_dot=float(np.median(np.abs(r.final_state[up, 7]))) if up.any() else None,
                reached=int(np.sum(np.isfinite(r.time_to_goal))),
                t_goal=float(np.nanmedian(r.time_to_goal)) if np.isfinite(r.time_to_goal).any()
                else None,
                closest=float(np.median(r.min_distance)) if r.min_distance is not None
                else None,
                final=r.final_state)


BALANCE_CASES = (
    ("ideal", "ideal", {}),
    ("ideal + estimator (perfect sensors)", "ideal", {"estimator": True}),
    ("ideal + actuators", "ideal", {"actuators": True}),
    ("ideal + friction (compensated)", "ideal", {"friction": True, "friction_comp": 1.0}),
    ("**paper**", "paper", {}),
    ("paper, estimator off (exact state; friction, limits, lag on)", "paper",
     {"estimator": False}),
    ("paper, actuators off (unlimited torque)", "paper", {"actuators": False}),
    ("paper, friction off (and so no compensation)", "paper", {"friction": False}),
    ("paper, tilt_bias = 0", "paper", {"tilt_bias": 0.0}),
    ("paper, friction_comp = 0", "paper", {"friction_comp": 0.0}),
    ("paper + slope 0.05 rad", "paper", {"slope": 0.05}),
)


def _run(task, ctrl, realism, over):
    return case(task, ctrl, realism, **over)


def balance_table() -> str:
    """Prop. 1 from its default start under each realism case; the improved law under paper."""
    rows = []
    for label, realism, over in BALANCE_CASES:
        d = _run("balance", "paper", realism, over)
        if label == "ideal":
            hw = _run("balance", "paper", "ideal", {"push": False})  # the hardware robot, all off
            same = np.array_equal(hw["final"][:, :8], d["final"][:, :8])  # + actuator states
            label = ("ideal (and the hardware robot with every switch off, "
                     + ("identical)" if same else "NOT identical)"))
        bold = label.startswith("**")
        falls = f"{d['fell']}/{N_SEEDS}"
        tf = "-" if d["t_fall"] is None else f"{d['t_fall']:.2g}"
        fin = "-" if d["lean"] is None else (
            f"{g2(d['lean'])} rad, alpha_dot {g2(d['alpha_dot'])}, gamma_dot "
            f"{g2(d['gamma_dot'])} rad/s")
        rows.append([label, f"**{falls}**" if bold else falls, f"**{tf}**" if bold else tf, fin])
    return table(["realism", "falls", "median t_fall [s]",
                  "final abs(lean) (median, runs up), final abs(alpha_dot), abs(gamma_dot)"], rows)


def balance_improved() -> str:
    """The improved balance law in the same cases as Prop. 1."""
    res = [_run("balance", "improved", realism, over) for _, realism, over in BALANCE_CASES]
    up = sum(d["fell"] == 0 for d in res)
    pap = res[[label for label, _, _ in BALANCE_CASES].index("**paper**")]
    return para(
        "The other balance law in the registry (`balance/improved`) "
        + ("stays up in all these cases" if up == len(res)
           else f"stays up in {up} of these {len(res)} cases")
        + f" (paper: {pap['fell']}/{N_SEEDS} falls, final lean "
        + ("-" if pap["lean"] is None else g2(pap["lean"])) + " rad).")


POSITION_CASES = (
    ("improved", "ideal", {}, "ideal"), ("improved", "paper", {}, "**paper**"),
    ("improved", "paper", {"estimator": False}, "paper, estimator off"),
    ("improved", "paper", {"actuators": False}, "paper, actuators off"),
    ("paper", "ideal", {}, "ideal"), ("paper", "paper", {}, "paper"),
    ("paper-tanh", "ideal", {}, "ideal"), ("paper-tanh", "paper", {}, "paper"),
)


def position_table() -> str:
    """The position laws from (3, 4) to (0, 0), ideal and paper hardware, 40 s."""
    rows, last = [], None
    for ctrl, realism, over, label in POSITION_CASES:
        d = _run("position", ctrl, realism, over)
        name = "" if ctrl == last else f"`position/{ctrl}`" + (
            " (Prop. 2, Sgn)" if ctrl == "paper" else "")
        last = ctrl
        falls = f"{d['fell']}/{N_SEEDS}" + (f" (median {d['t_fall']:.0f} s)" if d["fell"] else "")
        reached = f"{d['reached']}/{N_SEEDS}"
        tg = "-" if d["t_goal"] is None else f"{d['t_goal']:.2f}"
        cl = f"{d['closest']:.2g}" if d["closest"] < 0.1 else f"{d['closest']:.3g}"
        if label.startswith("**"):
            falls, reached, tg = f"**{falls}**", f"**{reached}**", f"**{tg}**"
        rows.append([name, label, falls, reached, tg, cl])
    ideal = _run("position", "improved", "ideal", {})
    paper = _run("position", "improved", "paper", {})
    later = paper["t_goal"] - ideal["t_goal"]
    every = ("in every seed" if paper["reached"] == N_SEEDS
             else f"in {paper['reached']} of {N_SEEDS} seeds")
    return table(["controller", "realism", "falls", "reached (5 cm)", "median time to goal [s]",
                  "median closest [m]"], rows) + "\n\n" + para(
        f"`position/improved` reaches the goal under the paper hardware {every}, {later:.2f} s "
        f"{'later' if later >= 0 else 'earlier'} than ideal (medians); its closest approach is "
        "then set by the camera (1 px = 1 cm, 1 px noise). The published laws do not reach the "
        "goal even ideally from this start; with noise they leave the (unstable) upright they "
        "otherwise keep and fall.")


def line_sentence() -> str:
    """The line laws (Sec. 7.3, to (5, 0)), ideal and paper hardware."""
    imp_i, imp_p = _run("line", "improved", "ideal", {}), _run("line", "improved", "paper", {})
    parts = []
    for ctrl in ("paper", "paper-tanh"):
        di, dp = _run("line", ctrl, "ideal", {}), _run("line", ctrl, "paper", {})
        parts.append((ctrl, di, dp))
    def tf(d):
        return "-" if d["t_fall"] is None else f"{d['t_fall']:.1f} s"
    return para(f"**Line** (Sec. 7.3, to (5, 0) m): `line/improved`: ideal {imp_i['reached']}/"
            f"{N_SEEDS} reached ({imp_i['t_goal']:.2f} s), paper {imp_p['reached']}/{N_SEEDS} "
            f"({imp_p['t_goal']:.2f} s), {imp_i['fell'] + imp_p['fell']} falls. "
            + " ".join(f"`line/{c}`: ideal {di['reached']}/{N_SEEDS} reached, {di['fell']} "
                       f"falls; paper {dp['reached']}/{N_SEEDS} reached, {dp['fell']}/{N_SEEDS} "
                       f"fall (median {tf(dp)})." for c, di, dp in parts))


PUSH_CASES = (("balance", "paper"), ("balance", "improved"), ("position", "improved"),
              ("position", "paper"), ("position", "paper-tanh"), ("line", "improved"),
              ("line", "paper"), ("line", "paper-tanh"))


def push_sentence() -> str:
    """A push of 0.3 rad/s at 2 s, under ideal and paper hardware, for every law above."""
    diff = []
    for task, ctrl in PUSH_CASES:
        for realism in ("ideal", "paper"):
            a = _run(task, ctrl, realism, {})
            b = _run(task, ctrl, realism, {"push": True})
            if (a["fell"], a["reached"]) != (b["fell"], b["reached"]):
                what = [f"falls {a['fell']} -> {b['fell']}"] if a["fell"] != b["fell"] else []
                if a["reached"] != b["reached"]:
                    what.append(f"reached {a['reached']} -> {b['reached']}")
                diff.append(f"`{task}/{ctrl}` under `realism = {realism}` ({', '.join(what)} "
                            f"of {N_SEEDS})")
    if not diff:
        return ("A push of 0.3 rad/s at t = 2 s (`push = 1`) changes none of these counts of "
                "falls and reaches.")
    return para("A push of 0.3 rad/s at t = 2 s (`push = 1`) changes the counts of falls and "
                "reaches of these laws only for " + "; ".join(diff) + ".")
