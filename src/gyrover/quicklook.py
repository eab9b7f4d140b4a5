"""Quick look at one run directory: a summary figure, a 3-D animation, an HTML replay.

A run directory is what ``gyrover run ... --out DIR`` writes: ``trajectory.csv`` (header
``t,x,y,alpha,beta,gamma,alpha_dot,beta_dot,gamma_dot,u1,u2``; x, y the contact point A)
and ``summary.json``. Everything here reads only those two files.

* :func:`plot_run` - four panels: lean beta, rates (alpha_dot, beta_dot, gamma_dot),
  plant inputs (torques u1, u2 in N m, or rate commands u_alpha, u_gamma in rad/s), and
  the contact-point path; written as PNG and SVG.
* :func:`animate_run` - the wheel in 3-D (rim, spokes turning with gamma, the path of A
  on the ground): MP4 through ffmpeg when matplotlib finds it, GIF otherwise.
* :func:`html_replay` - one self-contained HTML file (no network) that replays the run
  in 3-D on a canvas, with play/pause and a time slider.

Wheel geometry (``shared/paper/conventions.md``, :mod:`gyrover.derivation`): heading
frame ``A.x = (cos a, sin a, 0)``, ``A.y = (-sin a, cos a, 0)``; lean frame
``L.z = -cos b A.y + sin b N.z`` (contact point to centre), spin axis
``L.y = sin b A.y + cos b N.z``; centre ``C = A + R L.z``; the disk turns by gamma about
L.y.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

__all__ = ["RunDirError", "load_run", "plot_run", "quicklook_figure", "animate_run",
           "html_replay", "wheel_geometry"]

COLUMNS = ("t", "x", "y", "alpha", "beta", "gamma", "alpha_dot", "beta_dot", "gamma_dot",
           "u1", "u2")
#: the full robot's motor torques (drive, flywheel tilt, flywheel spin), read when present
MOTOR_COLUMNS = ("tau_d", "tau_t", "tau_s")


class RunDirError(ValueError):
    """The run directory is missing, unreadable or not a gyrover run (one-line message)."""


def load_run(run_dir: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """Read ``trajectory.csv`` and ``summary.json`` of a run directory.

    Returns
    -------
    (columns, summary) : (dict of name -> array (T,), dict)

    Raises
    ------
    RunDirError
        Missing directory or files, a CSV without the gyrover columns, fewer than two
        rows, non-numeric or non-finite values, or invalid JSON.
    """
    d = Path(run_dir)
    if not d.is_dir():
        raise RunDirError(f"{str(d)!r} is not a directory")
    csv, js = d / "trajectory.csv", d / "summary.json"
    for f in (csv, js):
        if not f.is_file():
            raise RunDirError(f"{str(d)!r} is not a gyrover run directory (no {f.name}; "
                              "write one with `gyrover run ... --out DIR`)")
    try:
        header = csv.open().readline().strip().split(",")
        data = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError, UnicodeDecodeError) as e:
        raise RunDirError(f"cannot read {str(csv)!r}: {e}") from None
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise RunDirError(f"{str(csv)!r} lacks column {missing[0]!r} (not a gyrover trajectory)")
    if data.shape[0] < 2 or data.shape[1] != len(header):
        raise RunDirError(f"{str(csv)!r} needs at least two rows of {len(header)} values")
    if not np.all(np.isfinite(data)):
        raise RunDirError(f"{str(csv)!r} holds non-finite values")
    try:
        summary = json.loads(js.read_text())
    except (OSError, ValueError, UnicodeDecodeError) as e:
        raise RunDirError(f"cannot read {str(js)!r}: {e}") from None
    if not isinstance(summary, dict):
        raise RunDirError(f"{str(js)!r} is not a gyrover run summary")
    cols = {c: data[:, header.index(c)] for c in COLUMNS + MOTOR_COLUMNS if c in header}
    if np.any(np.diff(cols["t"]) <= 0):
        raise RunDirError(f"{str(csv)!r}: time is not increasing")
    return cols, summary


def _title(summary: dict) -> str:
    s = f"{summary.get('task', '?')} / {summary.get('controller', '?')}"
    if summary.get("realism", "ideal") != "ideal":
        s += f", realism = {summary['realism']}"
    if summary.get("fell"):
        s += f" - fell at t = {summary.get('t_fall'):.3g} s"
    return s


def _out_dir(run_dir: Path, out: str | Path | None) -> Path:
    o = Path(out) if out is not None else Path(run_dir)
    try:
        o.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise RunDirError(f"cannot create {str(o)!r}: {e.strerror or e}") from None
    return o


def plot_run(run_dir: str | Path, out: str | Path | None = None,
             name: str = "quicklook") -> list[Path]:
    """Lean, rates, inputs and path of one run as ``NAME.png`` and ``NAME.svg``.

    Written into ``out`` (default: the run directory). Returns the two paths.
    """
    import matplotlib.pyplot as plt

    cols, summary = load_run(run_dir)
    fig = quicklook_figure(cols, summary)
    o = _out_dir(Path(run_dir), out)
    paths = [o / f"{name}.png", o / f"{name}.svg"]
    for p in paths:
        fig.savefig(p, bbox_inches="tight")
    plt.close(fig)
    return paths


def quicklook_figure(cols: dict[str, np.ndarray], summary: dict):
    """The quick-look figure of :func:`plot_run` (a matplotlib Figure): lean, rates, the
    inputs (the full robot: its motor torques tau_d, tau_t, tau_s) and the path."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    from .studies import figures  # noqa: F401  (Agg backend and the house style)

    t = cols["t"]
    torque = summary.get("plant", "torque") != "velocity"
    fig = plt.figure(figsize=(10.0, 6.4), layout="constrained")
    gs = fig.add_gridspec(3, 2, width_ratios=[1.5, 1.0])
    a0 = fig.add_subplot(gs[0, 0])
    a1 = fig.add_subplot(gs[1, 0], sharex=a0)
    a2 = fig.add_subplot(gs[2, 0], sharex=a0)
    a3 = fig.add_subplot(gs[:, 1])
    a0.plot(t, np.degrees(cols["beta"]), lw=1.2, color="C0")
    a0.axhline(90.0, color="k", lw=0.6, ls=":")
    a0.set_ylabel("lean β [deg]")
    for n, lab, c in (("alpha_dot", "α̇ steering", "C1"), ("beta_dot", "β̇ lean", "C0"),
                      ("gamma_dot", "γ̇ wheel", "C2")):
        a1.plot(t, cols[n], lw=1.1, color=c, label=lab)
    a1.set_ylabel("rates [rad/s]")
    a1.legend(loc="upper right", ncol=3)
    if "tau_d" in cols:  # the full robot: its motors (u1, u2 are the disk's inputs, zero)
        for n, lab, c, ls in (("tau_d", "τ_d drive", "C4", "--"),
                              ("tau_t", "τ_t flywheel tilt", "C3", "-"),
                              ("tau_s", "τ_s flywheel spin", "C5", ":")):
            if n in cols:
                a2.plot(t, cols[n], lw=1.0, color=c, ls=ls, label=lab)
        a2.set_ylabel("motor torques [N m]")
    else:
        a2.plot(t, cols["u1"], lw=1.0, color="C3", label="u1 (steering)" if torque else "u_α")
        a2.plot(t, cols["u2"], lw=1.0, color="C4", ls="--",
                label="u2 (drive)" if torque else "u_γ")
        a2.set_ylabel("torques [N m]" if torque else "rate commands [rad/s]")
    a2.set_xlabel("time [s]")
    a2.legend(loc="upper right", ncol=2)
    a3.plot(cols["x"], cols["y"], lw=1.2, color="C0", label="contact point A")
    a3.plot(cols["x"][0], cols["y"][0], "o", color="C0", ms=5, label="start")
    a3.plot(cols["x"][-1], cols["y"][-1], "s", color="C0", ms=5, label="end")
    goal = (summary.get("goal_x"), summary.get("goal_y"))
    if all(isinstance(g, int | float) for g in goal):
        a3.plot(*goal, "k*", ms=11, label="goal")
    a3.set_aspect("equal", adjustable="datalim")
    for axis in (a3.xaxis, a3.yaxis):  # a narrow panel: few ticks, no overlapping labels
        axis.set_major_locator(MaxNLocator(nbins=4))
    a3.set_xlabel("x [m]")
    a3.set_ylabel("y [m]")
    a3.set_title("path")
    a3.legend(loc="best")
    fig.suptitle(_title(summary))
    return fig


def wheel_geometry(R: float, x: np.ndarray, y: np.ndarray, alpha: np.ndarray,
                   beta: np.ndarray, gamma: np.ndarray, n_rim: int = 48) -> dict:
    """Rim, spokes, centre and spin axis of the wheel for each row (module docstring).

    Returns arrays ``rim`` (T, n_rim + 1, 3), ``spokes`` (T, 4, 2, 3), ``centre`` (T, 3),
    ``axis`` (T, 3) (unit spin axis L.y).
    """
    x, y, a, b, g = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (x, y, alpha, beta,
                                                                       gamma))
    ax_ = np.stack([np.cos(a), np.sin(a), 0 * a], -1)
    ay = np.stack([-np.sin(a), np.cos(a), 0 * a], -1)
    nz = np.array([0.0, 0.0, 1.0])
    lz = -np.cos(b)[:, None] * ay + np.sin(b)[:, None] * nz
    ly = np.sin(b)[:, None] * ay + np.cos(b)[:, None] * nz
    centre = np.stack([x, y, 0 * x], -1) + R * lz
    ph = np.linspace(0.0, 2 * math.pi, n_rim + 1)
    rim = centre[:, None] + R * (np.cos(ph)[None, :, None] * ax_[:, None]
                                 + np.sin(ph)[None, :, None] * lz[:, None])
    spokes = []
    for k in range(4):
        th = g + k * math.pi / 4
        d = np.cos(th)[:, None] * lz + np.sin(th)[:, None] * ax_
        spokes.append(np.stack([centre - R * d, centre + R * d], 1))
    return {"rim": rim, "spokes": np.stack(spokes, 1), "centre": centre, "axis": ly}


def _frames(t: np.ndarray, fps: float, max_frames: int) -> np.ndarray:
    """Row indices for an animation at ``fps`` in real time, at most ``max_frames``."""
    n = int(min(max_frames, max(2, math.floor((t[-1] - t[0]) * fps) + 1)))
    return np.unique(np.searchsorted(t, np.linspace(t[0], t[-1], n)).clip(0, t.size - 1))


def _radius(summary: dict) -> float:
    from .params import Params

    fs = summary.get("R")
    return float(fs) if isinstance(fs, int | float) and fs > 0 else Params().R


def animate_run(run_dir: str | Path, out: str | Path | None = None, *, fps: float = 20.0,
                max_frames: int = 300, fmt: str = "auto", name: str = "animation") -> Path:
    """Animated 3-D view of the wheel: ``NAME.mp4`` (ffmpeg) or ``NAME.gif``.

    ``fmt="auto"`` writes MP4 when matplotlib's ffmpeg writer is available, else GIF.
    The view follows the wheel; the contact point's path is drawn on the ground.
    """
    import matplotlib.pyplot as plt
    from matplotlib import animation

    from .studies import figures  # noqa: F401

    cols, summary = load_run(run_dir)
    if fmt not in ("auto", "mp4", "gif"):
        raise ValueError(f"unknown animation format {fmt!r} (auto, mp4 or gif)")
    if not (fps > 0 and math.isfinite(fps)) or max_frames < 2:
        raise ValueError("fps must be positive and max_frames at least 2")
    if fmt == "auto":
        fmt = "mp4" if animation.writers.is_available("ffmpeg") else "gif"
    elif fmt == "mp4" and not animation.writers.is_available("ffmpeg"):
        raise ValueError("MP4 needs ffmpeg, which is not installed (install it, or use "
                         "--format gif)")
    R = _radius(summary)
    idx = _frames(cols["t"], fps, max_frames)
    geo = wheel_geometry(R, *(cols[n][idx] for n in ("x", "y", "alpha", "beta", "gamma")))
    fig = plt.figure(figsize=(6.4, 5.2))
    ax = fig.add_subplot(projection="3d")
    (rim,) = ax.plot([], [], [], color="C0", lw=2.0)
    spokes = [ax.plot([], [], [], color="C0", lw=0.8)[0] for _ in range(4)]
    (axis,) = ax.plot([], [], [], color="C3", lw=1.5)
    (path,) = ax.plot([], [], [], color="0.4", lw=1.0)
    label = ax.text2D(0.02, 0.95, "", transform=ax.transAxes)
    ax.set_title(_title(summary), fontsize=9)
    span = 2.5 * R  # half width of the view box that follows the wheel
    px, py = cols["x"][idx], cols["y"][idx]

    def draw(k: int):
        c = geo["centre"][k]
        r = geo["rim"][k]
        rim.set_data_3d(r[:, 0], r[:, 1], r[:, 2])
        for j, sp in enumerate(spokes):
            s = geo["spokes"][k, j]
            sp.set_data_3d(s[:, 0], s[:, 1], s[:, 2])
        e = np.stack([c - 0.6 * R * geo["axis"][k], c + 0.6 * R * geo["axis"][k]])
        axis.set_data_3d(e[:, 0], e[:, 1], e[:, 2])
        # mplot3d does not clip: hide the part of the path outside the view box
        inside = (np.abs(px[:k + 1] - c[0]) <= span) & (np.abs(py[:k + 1] - c[1]) <= span)
        path.set_data_3d(np.where(inside, px[:k + 1], np.nan),
                         np.where(inside, py[:k + 1], np.nan), np.zeros(k + 1))
        ax.set_xlim(c[0] - span, c[0] + span)
        ax.set_ylim(c[1] - span, c[1] + span)
        ax.set_zlim(0.0, 1.25 * span)
        label.set_text(f"t = {cols['t'][idx[k]]:.2f} s   β = "
                       f"{math.degrees(cols['beta'][idx[k]]):.1f}°")
        return [rim, *spokes, axis, path, label]

    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_box_aspect((2, 2, 1.25))
    anim = animation.FuncAnimation(fig, draw, frames=len(idx), blit=False)
    o = _out_dir(Path(run_dir), out)
    path_out = o / f"{name}.{fmt}"
    writer = (animation.FFMpegWriter(fps=fps, codec="libx264",
                                     extra_args=["-pix_fmt", "yuv420p"])
              if fmt == "mp4" else animation.PillowWriter(fps=fps))
    try:
        anim.save(path_out, writer=writer, dpi=80)
    finally:
        plt.close(fig)
    return path_out


_HTML = """<!doctype html>
<html><head><meta charset="utf-8"><title>gyrover replay: __TITLE__</title>
<style>body{font-family:system-ui,sans-serif;margin:1rem;color:#222}
canvas{border:1px solid #ccc;display:block;margin:.5rem 0}#info{font-size:.9rem}</style>
</head><body>
<h3 id="title"></h3>
<canvas id="view" width="720" height="480"></canvas>
<div><button id="play">pause</button>
<input id="slider" type="range" min="0" value="0" style="width:520px">
<span id="info"></span></div>
<p style="font-size:.8rem;color:#666">Drag to rotate the view. Blue: wheel (spokes turn
with γ), red: spin axis, grey: path of the contact point A. Self-contained: no network.</p>
<script id="run-data" type="application/json">__DATA__</script>
<script>
"use strict";
const D = JSON.parse(document.getElementById("run-data").textContent);
document.getElementById("title").textContent = D.title;
const cv = document.getElementById("view"), cx = cv.getContext("2d");
const slider = document.getElementById("slider"), info = document.getElementById("info");
const btn = document.getElementById("play");
const n = D.t.length, R = D.R;
slider.max = n - 1;
let k = 0, playing = true, az = -0.9, el = 0.45, last = null, t0 = null, drag = null;
function geo(i) {
  const a = D.alpha[i], b = D.beta[i], g = D.gamma[i];
  const Ax = [Math.cos(a), Math.sin(a), 0], Ay = [-Math.sin(a), Math.cos(a), 0];
  const Lz = [-Math.cos(b) * Ay[0], -Math.cos(b) * Ay[1], Math.sin(b)];
  const Ly = [Math.sin(b) * Ay[0], Math.sin(b) * Ay[1], Math.cos(b)];
  const C = [D.x[i] + R * Lz[0], D.y[i] + R * Lz[1], R * Lz[2]];
  const pt = (u, v, s) => [C[0] + s * (u * Ax[0] + v * Lz[0]), C[1] + s * (u * Ax[1] + v * Lz[1]),
                           C[2] + s * (u * Ax[2] + v * Lz[2])];
  const rim = [];
  for (let j = 0; j <= 48; j++) {
    const p = 2 * Math.PI * j / 48;
    rim.push(pt(Math.cos(p), Math.sin(p), R));
  }
  const spokes = [];
  for (let j = 0; j < 4; j++) { const th = g + j * Math.PI / 4;
    spokes.push([pt(-Math.sin(th), -Math.cos(th), R), pt(Math.sin(th), Math.cos(th), R)]); }
  const axis = [[C[0] - 0.6 * R * Ly[0], C[1] - 0.6 * R * Ly[1], C[2] - 0.6 * R * Ly[2]],
                [C[0] + 0.6 * R * Ly[0], C[1] + 0.6 * R * Ly[1], C[2] + 0.6 * R * Ly[2]]];
  return {C, rim, spokes, axis};
}
function project(p, c) {  // orthographic view centred on the wheel, azimuth az, elevation el
  const x = p[0] - c[0], y = p[1] - c[1], z = p[2];
  const u = Math.cos(az) * x + Math.sin(az) * y;
  const w = -Math.sin(az) * x + Math.cos(az) * y;
  const v = Math.cos(el) * z - Math.sin(el) * w;
  const s = cv.height / (7 * R);
  return [cv.width / 2 + s * u, cv.height * 0.8 - s * v];
}
function line(pts, c, col, lw) {
  cx.strokeStyle = col; cx.lineWidth = lw; cx.beginPath();
  pts.forEach((p, j) => {
    const q = project(p, c);
    if (j) cx.lineTo(q[0], q[1]); else cx.moveTo(q[0], q[1]);
  });
  cx.stroke();
}
function draw() {
  const G = geo(k), c = G.C;
  cx.fillStyle = "#fff"; cx.fillRect(0, 0, cv.width, cv.height);
  for (let gx = -6; gx <= 6; gx++) {  // ground grid, R spacing, around the wheel
    const x0 = Math.round(c[0] / R) * R;
    const y0 = Math.round(c[1] / R) * R;
    line([[x0 + gx * R, y0 - 6 * R, 0], [x0 + gx * R, y0 + 6 * R, 0]], c, "#eee", 1);
    line([[x0 - 6 * R, y0 + gx * R, 0], [x0 + 6 * R, y0 + gx * R, 0]], c, "#eee", 1);
  }
  const path = [];
  for (let i = 0; i <= k; i++) path.push([D.x[i], D.y[i], 0]);
  if (path.length > 1) line(path, c, "#777", 1.2);
  line(G.rim, c, "#1f77b4", 2.5);
  G.spokes.forEach(s => line(s, c, "#1f77b4", 1));
  line(G.axis, c, "#d62728", 2);
  info.textContent = "t = " + D.t[k].toFixed(2) + " s   beta = "
    + (D.beta[k] * 180 / Math.PI).toFixed(1) + " deg   gamma_dot = "
    + D.gamma_dot[k].toFixed(2) + " rad/s";
  slider.value = k;
  document.body.dataset.frame = k;
}
function tick(ts) {
  if (playing) {
    if (t0 === null) { t0 = ts - 1000 * (D.t[k] - D.t[0]); }
    const tt = D.t[0] + (ts - t0) / 1000;
    while (k < n - 1 && D.t[k + 1] <= tt) k++;
    if (k >= n - 1) { playing = false; btn.textContent = "replay"; }
    draw();
  }
  requestAnimationFrame(tick);
}
btn.onclick = () => {
  if (!playing && k >= n - 1) k = 0;
  playing = !playing; t0 = null; btn.textContent = playing ? "pause" : "play";
};
slider.oninput = () => { k = +slider.value; playing = false; btn.textContent = "play"; draw(); };
cv.onmousedown = e => { drag = [e.clientX, e.clientY, az, el]; };
window.onmouseup = () => { drag = null; };
cv.onmousemove = e => { if (!drag) return;
  az = drag[2] + (e.clientX - drag[0]) / 150;
  el = Math.max(-0.2, Math.min(1.5, drag[3] + (e.clientY - drag[1]) / 150));
  draw(); };
draw();
requestAnimationFrame(tick);
</script></body></html>
"""


def html_replay(run_dir: str | Path, out: str | Path | None = None, *, fps: float = 50.0,
                max_frames: int = 5000, name: str = "replay") -> Path:
    """A self-contained HTML replay (``NAME.html``): data inlined, no external resource."""
    import html as _html

    cols, summary = load_run(run_dir)
    idx = _frames(cols["t"], fps, max_frames)
    data = {"title": _title(summary), "R": _radius(summary)}
    for c in ("t", "x", "y", "alpha", "beta", "gamma", "gamma_dot"):
        data[c] = [float(f"{v:.7g}") for v in cols[c][idx]]
    # JSON inside <script>: escape "</" so the data cannot close the element
    blob = json.dumps(data, allow_nan=False, separators=(",", ":")).replace("</", "<\\/")
    text = _HTML.replace("__TITLE__", _html.escape(data["title"])).replace("__DATA__", blob)
    o = _out_dir(Path(run_dir), out)
    p = o / f"{name}.html"
    p.write_text(text)
    return p
