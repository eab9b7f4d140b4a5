"""Figures in the style of the paper's Figs. 8-13 (matplotlib, Agg backend)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .sim import Result  # noqa: E402

__all__ = ["sensor_panels", "lean_vs_closed_form", "xy_paths", "save"]

plt.rcParams.update({
    "figure.dpi": 110, "axes.grid": True, "grid.alpha": 0.3, "axes.spines.top": False,
    "axes.spines.right": False, "font.size": 9, "legend.fontsize": 8, "legend.frameon": False,
})


def save(fig, path: str | Path) -> Path:
    path = Path(path)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path


def sensor_panels(runs: Sequence[tuple[str, Result]], title: str, inputs: str = "torque"):
    """Stacked time series like the paper's 'sensor data' figures (Figs. 8, 10, 13).

    Panels: lean angle beta [deg], lean rate beta_dot [deg/s], steering rate
    alpha_dot [rad/s], wheel rate gamma_dot [rad/s], and the plant inputs.
    """
    fig, axes = plt.subplots(5, 1, figsize=(7.0, 8.2), sharex=True, layout="constrained")
    for label, r in runs:
        (h,) = axes[0].plot(r.t, np.degrees(r["beta"]), label=label, lw=1.1)
        c = h.get_color()
        axes[1].plot(r.t, np.degrees(r["beta_dot"]), lw=1.1, color=c)
        axes[2].plot(r.t, r["alpha_dot"], lw=1.1, color=c)
        axes[3].plot(r.t, r["gamma_dot"], lw=1.1, color=c)
        axes[4].plot(r.t, r["u1"], lw=1.0, color=c, label=f"{label}: u1")
        axes[4].plot(r.t, r["u2"], lw=1.0, ls="--", color=c, label=f"{label}: u2")
    axes[0].axhline(90.0, color="k", lw=0.6, ls=":")
    axes[0].set_ylabel("lean β\n[deg]")
    axes[1].set_ylabel("lean rate β̇\n[deg/s]")
    axes[2].set_ylabel("steering rate α̇\n[rad/s]")
    axes[3].set_ylabel("wheel rate γ̇\n[rad/s]")
    axes[4].set_ylabel("torques u1, u2\n[N m]" if inputs == "torque"
                       else "commands u_α, u_γ\n[rad/s]")
    axes[4].set_xlabel("time [s]")
    axes[0].legend(loc="upper right", ncol=min(3, len(runs)))
    axes[4].text(0.01, 0.95, "solid: u1 (steering), dashed: u2 (drive)" if inputs == "torque"
                 else "solid: u_α, dashed: u_γ", transform=axes[4].transAxes, va="top",
                 fontsize=8)
    fig.suptitle(title)
    return fig


def lean_vs_closed_form(r: Result, e_closed: np.ndarray, title: str, sampled: Result | None = None):
    """beta - pi/2 from simulation against the closed form of Sec. 4, with the error."""
    fig, (a0, a1) = plt.subplots(2, 1, figsize=(7.0, 4.6), sharex=True, layout="constrained",
                                 gridspec_kw={"height_ratios": [2, 1]})
    e = r["beta"] - math.pi / 2
    a0.plot(r.t, e, lw=2.2, alpha=0.5, label="simulation, continuous control")
    a0.plot(r.t, e_closed, "k--", lw=1.0, label="closed form (Sec. 4)")
    if sampled is not None:
        a0.plot(sampled.t, sampled["beta"] - math.pi / 2, lw=1.0, label="simulation, 1 ms ZOH")
    a0.set_ylabel("β − π/2 [rad]")
    a0.legend()
    a1.semilogy(r.t, np.abs(e - e_closed) + 1e-17, lw=1.0, label="|continuous − closed form|")
    if sampled is not None:
        n = min(len(sampled.t), len(e_closed))
        a1.semilogy(sampled.t[:n], np.abs(sampled["beta"][:n] - math.pi / 2 - e_closed[:n])
                    + 1e-17, lw=1.0, label="|1 ms ZOH − closed form|")
    a1.set_ylabel("deviation [rad]")
    a1.set_xlabel("time [s]")
    a1.legend()
    fig.suptitle(title)
    return fig


def xy_paths(runs: Sequence[tuple[str, Result]], title: str, goal=None, line=None,
             waypoints=None):
    """Contact-point paths in the plane (like Figs. 9 and 12)."""
    fig, ax = plt.subplots(figsize=(6.0, 5.4), layout="constrained")
    for label, r in runs:
        (h,) = ax.plot(r["x"], r["y"], lw=1.2, label=label)
        ax.plot(r["x"][0], r["y"][0], "o", color=h.get_color(), ms=4)
        ax.plot(r["x"][-1], r["y"][-1], "s", color=h.get_color(), ms=4)
    if goal is not None:
        ax.plot(*goal, "k*", ms=12, label="goal")
    if line is not None:
        (x1, y1), (x2, y2) = line
        ax.plot([x1, x2], [y1, y2], "k--", lw=1.0, label="reference line")
    if waypoints is not None:
        w = np.asarray(waypoints)
        ax.plot(w[:, 0], w[:, 1], "k--o", lw=1.0, ms=4, label="route")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="best")
    ax.set_title(title)
    return fig
