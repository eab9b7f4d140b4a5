"""Helpers shared by the generators: fixed starts, batch runs, number formatting."""

from __future__ import annotations

import textwrap

import numpy as np

from gyrover.control.registry import get_controller
from gyrover.params import Params
from gyrover.sim import simulate_batch
from gyrover.tasks import get_task

PP = Params().as_array()
REF = {"position": np.array([0.0, 0.0]), "line": np.array([0.0, 0.0, 5.0, 0.0])}
GOAL = {"position": (0.0, 0.0), "line": (5.0, 0.0)}
HALF_PI = 0.5 * np.pi


def starts(n: int, seed: int, goal, dmin: float = 1.0, dmax: float = 8.0, lean: float = 0.1,
           bdot: float = 0.0) -> np.ndarray:
    """n starts at dmin-dmax m from goal, any bearing and heading, |lean| <= lean.

    Drawn from ``numpy.random.default_rng(seed)`` in the order of tracking-findings.md's
    original script, so the seeds name the same starts.
    """
    rng = np.random.default_rng(seed)
    d = rng.uniform(dmin, dmax, n)
    b = rng.uniform(-np.pi, np.pi, n)
    s0 = np.zeros((n, 8))
    s0[:, 0] = goal[0] + d * np.cos(b)
    s0[:, 1] = goal[1] + d * np.sin(b)
    s0[:, 2] = rng.uniform(-np.pi, np.pi, n)
    s0[:, 3] = HALF_PI + rng.uniform(-lean, lean, n)
    s0[:, 6] = rng.uniform(-bdot, bdot, n)
    return s0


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
