"""Helpers shared by the generators: fixed starts, batch runs, number formatting."""

from __future__ import annotations

import textwrap

import numpy as np

from gyrover.control.registry import get_controller
from gyrover.params import P_IX, P_IZ, P_M, P_R, Params
from gyrover.sim import simulate_batch
from gyrover.studies.sampling import uniform_box
from gyrover.tasks import get_task

PP = Params().as_array()
REF = {"position": np.array([0.0, 0.0]), "line": np.array([0.0, 0.0, 5.0, 0.0])}
GOAL = {"position": (0.0, 0.0), "line": (5.0, 0.0)}
HALF_PI = 0.5 * np.pi


#: The channels of :func:`starts`, in the order of :func:`gyrover.studies.sampling.uniform_box`.
START_CHANNELS = ("distance", "bearing", "heading", "lean", "beta_dot")


def starts(n: int, seed: int, goal, dmin: float = 1.0, dmax: float = 8.0, lean: float = 0.1,
           bdot: float = 0.0) -> np.ndarray:
    """n starts at dmin-dmax m from goal, any bearing and heading, |lean| <= lean.

    Drawn by the one start sampler (:func:`gyrover.studies.sampling.uniform_box`, base seed
    ``seed``): run i's distance, bearing, heading, lean and beta_dot are channels 0-4 of
    run i, each uniform in its range (the distance uniform in dmin-dmax, not in area).
    """
    u = uniform_box(seed, n, dict(zip(START_CHANNELS, ((dmin, dmax), (-np.pi, np.pi),
                                                       (-np.pi, np.pi), (-lean, lean),
                                                       (-bdot, bdot)), strict=True)))
    s0 = np.zeros((n, 8))
    s0[:, 0] = goal[0] + u["distance"] * np.cos(u["bearing"])
    s0[:, 1] = goal[1] + u["distance"] * np.sin(u["bearing"])
    s0[:, 2] = u["heading"]
    s0[:, 3] = HALF_PI + u["lean"]
    s0[:, 6] = u["beta_dot"]
    return s0


def mismatch(n: int, seed: int) -> np.ndarray:
    """n controller models with m, R and I_x (I_z with I_x) each off by a factor in 0.9-1.1.

    The factors are channels 0-2 of :func:`gyrover.studies.sampling.uniform_box` under base
    seed ``seed`` (a seed no start of the same table uses).
    """
    fac = uniform_box(seed, n, {"m": (0.9, 1.1), "R": (0.9, 1.1), "I": (0.9, 1.1)})
    pc = np.tile(PP, (n, 1))
    pc[:, P_M] *= fac["m"]
    pc[:, P_R] *= fac["R"]
    pc[:, P_IX] *= fac["I"]
    pc[:, P_IZ] *= fac["I"]
    return pc


def run(task: str, name: str, s0: np.ndarray, cp: float = 1e-3, rec: float | None = None,
        ctrl_params=None, duration: float = 40.0, **gains):
    """One batch of ``task/name`` on the compiled engine, ideal robot, default params."""
    c = get_controller(task, name)
    return simulate_batch(c, s0, engine="numba", plant_params=PP, ctrl_params=ctrl_params,
                          gains=c.gain_vector(c.gains(**gains)), ref=REF[task],
                          duration=duration, control_period=cp,
                          distance=get_task(task).distance, record_period=rec)


def stats(task: str, r, s0: np.ndarray) -> dict:
    """Counts and medians of one batch (falls, reached, time to goal, final distance)."""
    T = get_task(task)
    fin = np.array([T.distance(f, REF[task]) for f in r.final_state])
    tg = r.time_to_goal
    out = dict(n=len(s0), fell=int(r.fell.sum()), reached=int(np.sum(~np.isnan(tg))),
               d0_median=float(np.median([T.distance(s, REF[task]) for s in s0])))
    if np.any(~r.fell):
        out["final_dist_median"] = float(np.median(fin[~r.fell]))
    if np.any(~np.isnan(tg)):
        out["t_goal_median"] = float(np.nanmedian(tg))
        out["t_goal_max"] = float(np.nanmax(tg))
    if r.fell.any():
        out["t_fall_median"] = float(np.nanmedian(r.t_fall))
    out["max_lean"] = float(r.max_abs_lean_error.max())
    return out


def table(header: list[str], rows: list[list]) -> str:
    """A markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def f(x: float, nd: int) -> str:
    """``x`` with ``nd`` decimals; '-' for None or NaN."""
    if x is None or not np.isfinite(x):
        return "-"
    return f"{x:.{nd}f}"


def g2(x: float) -> str:
    """``x`` with one significant digit in the style 3e-4 (or 0.14 for >= 0.01)."""
    if x >= 0.01:
        return f"{x:.2g}"
    m, e = f"{x:.0e}".split("e")
    return f"{m}e{int(e)}"


def para(text: str, indent: str = "") -> str:
    """``text`` wrapped at 100 columns (continuation lines indented by ``indent``)."""
    return textwrap.fill(text, width=100, subsequent_indent=indent, break_on_hyphens=False,
                         break_long_words=False)
