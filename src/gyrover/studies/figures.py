"""Figures (matplotlib, Agg backend): the paper's style and the study maps.

* Time series and paths in the style of the paper's Figs. 8-13: :func:`sensor_panels`,
  :func:`lean_vs_closed_form`, :func:`xy_paths` (the report and the run quick look).
* The maps of the batch studies: :func:`roa_balance_figure` (with the boundary of the
  domain D of Prop. 1, sigma = pi/2, from :func:`gyrover.control.balance.sigma`),
  :func:`roa_tracking_figure`, :func:`sweep_figure`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..control.balance import sigma  # noqa: E402
from ..sim import Result  # noqa: E402

__all__ = ["sensor_panels", "lean_vs_closed_form", "xy_paths", "save", "roa_balance_figure",
           "roa_tracking_figure", "sweep_figure"]

HALF_PI = 0.5 * math.pi

plt.rcParams.update({
    "figure.dpi": 110, "axes.grid": True, "grid.alpha": 0.3, "axes.spines.top": False,
    "axes.spines.right": False, "font.size": 9, "legend.fontsize": 8, "legend.frameon": False,
})


def save(fig, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (its folder made if missing) at the house dpi and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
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


def _edges(v: np.ndarray) -> np.ndarray:
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    m = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - m[0]], m, [2 * v[-1] - m[-1]]])


def _d_boundary(ax, A: np.ndarray, Bd: np.ndarray) -> None:
    aa, bb = np.meshgrid(np.linspace(A[0], A[-1], 300), np.linspace(Bd[0], Bd[-1], 300),
                         indexing="ij")
    ax.contour(aa, bb, sigma(aa, bb, 0.0), levels=[HALF_PI], colors="k", linewidths=1.5)


def roa_balance_figure(result: Mapping[str, Any], path: str | Path) -> Path:
    """Heat maps of :func:`roa_balance`: the fraction of ``alpha_dot0`` values that
    converge at each ``(beta0 - pi/2, beta_dot0)``, and slices at single ``alpha_dot0``,
    each with the boundary of D (sigma = pi/2, black). Returns the PNG path."""
    A, Bd, Ad = (result["axes"][k] for k in ("beta0_offset", "beta_dot0", "alpha_dot0"))
    conv = result["converged"]
    picks = sorted(set(np.linspace(0, Ad.size - 1, min(Ad.size, 3)).round().astype(int)))
    ncol = 1 + len(picks)
    fig, axes = plt.subplots(1, ncol, figsize=(4.2 * ncol, 4.0), squeeze=False)
    axes = axes[0]
    s = result["summary"]
    maps = [(conv.mean(axis=2), f"fraction of {Ad.size} alpha_dot0 values converging")]
    maps += [(conv[:, :, k].astype(float), f"alpha_dot0 = {Ad[k]:.3g} rad/s") for k in picks]
    for ax, (m, title) in zip(axes, maps, strict=True):
        im = ax.pcolormesh(_edges(A), _edges(Bd), m.T, cmap="viridis", vmin=0, vmax=1,
                           shading="flat")
        _d_boundary(ax, A, Bd)
        ax.grid(False)  # a map: the house style's grid would cross its cells
        ax.set_xlabel("beta(0) - pi/2 [rad]")
        ax.set_title(title, fontsize=9)
    axes[0].set_ylabel("beta_dot(0) [rad/s]")
    fig.colorbar(im, ax=list(axes), shrink=0.85, label="converged")
    frac = s["fraction_of_D_converged"]
    fig.suptitle(
        f"balance/{s['controller']}: region of attraction vs D (black: sigma = pi/2). "
        f"D converges: {'n/a' if frac is None else f'{100 * frac:.1f}%'}; converged outside "
        f"D: {s['n_converged_outside_D']} of {s['n_runs'] - s['n_in_D']} starts",
        fontsize=10)
    return save(fig, path)


def roa_tracking_figure(result: Mapping[str, Any], path: str | Path) -> Path:
    """Heat maps of :func:`roa_tracking`: success fraction over headings and median time
    to goal at each start (x0, y0), the goal marked. Returns the PNG path."""
    X, Y, H = (result["axes"][k] for k in ("x0", "y0", "alpha0"))
    ok = result["success"]
    ttg = np.where(ok, result["time_to_goal"], np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        med = np.nanmedian(ttg, axis=2)
    s = result["summary"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    im0 = axes[0].pcolormesh(_edges(X), _edges(Y), ok.mean(axis=2).T, cmap="viridis", vmin=0,
                             vmax=1, shading="flat")
    fig.colorbar(im0, ax=axes[0], label=f"success fraction over {H.size} headings")
    im1 = axes[1].pcolormesh(_edges(X), _edges(Y), med.T, cmap="magma_r", shading="flat")
    fig.colorbar(im1, ax=axes[1], label="median time to goal [s]")
    ref = s.get("ref", [])
    for ax in axes:
        ax.grid(False)  # a map: the house style's grid would cross its cells
        if s["task"] == "position" and len(ref) >= 2:
            ax.plot(ref[0], ref[1], "r*", ms=12, label="goal")
        elif s["task"] == "line" and len(ref) >= 4:
            ax.plot([ref[0], ref[2]], [ref[1], ref[3]], "r-", lw=2, label="line")
        ax.set_xlabel("x0 [m]")
        ax.set_aspect("equal")
    axes[0].set_ylabel("y0 [m]")
    fig.suptitle(f"{s['task']}/{s['controller']}: success {100 * s['success_rate']:.1f}% of "
                 f"{s['n_runs']} starts (T = {s['duration']:g} s)", fontsize=10)
    return save(fig, path)


def sweep_figure(result: Mapping[str, Any], path: str | Path) -> Path:
    """Success rate and mean time to goal over the sweep grid (a line plot for one
    parameter, heat maps for two; with more, the first two axes averaged over the rest)."""
    names = list(result["axes"])
    s = result["summary"]
    sr, tg = result["success_rate"], result["time_to_goal_mean"]
    if len(names) > 2:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            extra = tuple(range(2, len(names)))
            sr, tg = sr.mean(axis=extra), np.nanmean(tg, axis=extra)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.0))
    if len(names) == 0:
        axes[0].bar(["all"], [float(sr)])
        axes[1].bar(["all"], [float(tg) if np.isfinite(tg) else 0.0])
    elif len(names) == 1:
        v = result["axes"][names[0]]
        axes[0].plot(v, sr, "o-")
        axes[1].plot(v, tg, "o-")
        for ax in axes:
            ax.set_xlabel(names[0])
        axes[0].set_ylim(-0.02, 1.02)
    else:
        u, w = result["axes"][names[0]], result["axes"][names[1]]
        for ax, m, label, cmap in ((axes[0], sr, "success rate", "viridis"),
                                   (axes[1], tg, "mean time to goal [s]", "magma_r")):
            im = ax.pcolormesh(_edges(u), _edges(w), np.asarray(m).T, cmap=cmap,
                               shading="flat", **({"vmin": 0, "vmax": 1} if cmap == "viridis"
                                                  else {}))
            fig.colorbar(im, ax=ax, label=label)
            ax.grid(False)  # a map: the house style's grid would cross its cells
            ax.set_xlabel(names[0])
            ax.set_ylabel(names[1])
    axes[0].set_title("success rate", fontsize=9)
    axes[1].set_title("mean time to goal (successful runs) [s]", fontsize=9)
    fig.suptitle(f"sweep {s['task']}/{s['controller']}: {s['n_points']} points x "
                 f"{s['runs_per_point']} runs" + (" (axes 3+ averaged)" if len(names) > 2
                                                  else ""), fontsize=10)
    return save(fig, path)
