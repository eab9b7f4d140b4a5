"""Timing of the live on-board system (``gyrover robot --clock real``), as histograms.

    python benchmarks/system_timing.py --duration 60                 # balance, 1 kHz
    python benchmarks/system_timing.py --duration 60 --set control_period=0.005
    python benchmarks/system_timing.py --from-run RUN_DIR            # a finished run
    python benchmarks/system_timing.py --duration 600 --log run.mcap --set ...  # recorded

Runs the real programs (separate processes, zenoh over Unix sockets) headless and prints
one Markdown table: the sensor server's period error (wake-up after the absolute
deadline), the controller's sensor-to-command latency, the periods whose command did not
arrive in time (missed; excluding machine stalls, > 20 ms late, which are counted apart),
and the run's outcome. ``--json FILE`` writes the figures and the histogram bins.
These are benchmark figures, not assertions; the machine's load is printed with them.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path


def figures(summary: dict) -> dict:
    c = summary["counters"]
    frames = c["frames"]
    missed = c["missed_commands"]
    t = summary["timing"]
    return {
        "ended": summary["ended"], "t_end_s": summary["t_end"],
        "control_period_s": summary.get("control_period"),
        "sensor_period_error": t.get("sensor_period_error"),
        "sensor_to_command": t.get("sensor_to_command"),
        "frames": frames, "missed_commands": missed,
        "missed_pct": 100.0 * missed / frames if frames else None,
        # answers that came after their own period and were applied at the next one
        # (summaries before this counter had none: those answers were dropped as missed)
        "late_commands": c.get("late_commands"),
        # frames the controller never answered (it took the newest frame when behind)
        "controller_frame_gaps": summary.get("controller_counters", {}).get("frame_gaps"),
        "overruns": c["overruns"], "overrun_periods": c.get("overrun_periods"),
        "stalls": c.get("stalls"), "stall_periods": c["stall_periods"],
        "stall": t.get("stall"), "safety_engaged": c["safety_engaged"],
        "wall_s": summary["wall_s"], "histograms": summary.get("histograms"),
    }


def log_figures(path: Path) -> dict:
    """From the flight log: where the robot went (the true contact point's range, path
    length, mean speed), the camera's fixes (how many, how many in view) and the
    estimator's position error against the truth at the same period (median, max)."""
    import numpy as np

    from gyrover.system import messages as M
    from gyrover.system.recorder import read_log

    truth, est, fixes = {}, {}, []
    for _, m, _ in read_log(path):
        if isinstance(m, M.Truth):
            truth[m.k] = (m.x, m.y)
        elif isinstance(m, M.SensorFrame):
            est[m.k] = (m.x, m.y)
        elif isinstance(m, M.CameraFix):
            fixes.append(m)
    fixes = list({f.frame: f for f in fixes}.values())  # camera/fix and its relay
    xy = np.array([truth[k] for k in sorted(truth)])
    ks = sorted(set(truth) & set(est))
    err = np.hypot(*(np.array([est[k] for k in ks]) - np.array([truth[k] for k in ks])).T)
    path_m = float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0
    return {"x_range_m": [float(xy[:, 0].min()), float(xy[:, 0].max())],
            "y_range_m": [float(xy[:, 1].min()), float(xy[:, 1].max())],
            "path_m": path_m, "camera_fixes": len(fixes),
            "camera_fixes_in_view": sum(bool(f.in_view) for f in fixes),
            "estimate_error_m": {"median": float(np.median(err)), "max": float(err.max())}
            if len(ks) else None}


def table(f: dict, load: str) -> str:
    def row(name, s):
        if not s or not s.get("n"):
            return f"| {name} | 0 | | | | |"
        return (f"| {name} | {s['n']} | {s['p50_ms']:.3f} | {s['p99_ms']:.3f} | "
                f"{s['p999_ms']:.3f} | {s['max_ms']:.1f} |")

    hist = []
    for name, h in (f.get("histograms") or {}).items():
        if name in ("sensor_period_error", "sensor_to_command") and h:
            e = h["edges_ms"]
            bins = [f"{e[i]:g}-{e[i + 1]:g}" for i in range(len(e) - 1)] + [f">{e[-1]:g}"]
            hist.append(f"| {name} | " + " | ".join(f"{b}: {c}" for b, c in
                                                    zip(bins, h["counts"], strict=True) if c)
                        + " |")
    lines = ["| quantity [ms] | n | p50 | p99 | p99.9 | max |", "|---|---|---|---|---|---|",
             row("sensor period error", f["sensor_period_error"]),
             row("sensor-to-command latency", f["sensor_to_command"]),
             row("machine stalls (> 20 ms)", f["stall"]), "",
             f"ended: {f['ended']} at t = {f['t_end_s']:.3f} s; frames {f['frames']}, "
             f"missed commands {f['missed_commands']} ({f['missed_pct']:.2f} %), late "
             f"commands {f['late_commands']}, frames the controller skipped "
             f"{f['controller_frame_gaps']}, overruns "
             f"{f['overruns']} ({f['overrun_periods']} periods), stalls {f['stalls']} "
             f"({f['stall_periods']} periods), safety law engaged {f['safety_engaged']}x; "
             f"wall {f['wall_s']:.0f} s; load average when this table was made: {load}", "",
             "| histogram | bins [ms]: counts |", "|---|---|", *hist]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--mode", default="balance")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--from-run", type=Path)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--plot", type=Path, help="write the histograms as a figure (SVG/PNG)")
    ap.add_argument("--title", default="")
    ap.add_argument("--log", type=Path, help="record the run (the flight recorder runs too)")
    ap.add_argument("--circle", type=float, help="balance mode circling with this radius [m]")
    ap.add_argument("--goal", help="position mode's goal X,Y")
    a = ap.parse_args()
    if a.from_run is not None:
        summary = json.loads((a.from_run / "summary.json").read_text())
    else:
        rd = Path(tempfile.mkdtemp(prefix="gyrover-bench-"))
        cmd = [sys.executable, "-m", "gyrover", "robot", "--headless", "--clock", "real",
               "--mode", a.mode, "--duration", str(a.duration), "--run-dir", str(rd),
               "--json"]
        for s in a.set:
            cmd += ["--set", s]
        if a.log is not None:
            cmd += ["--log", str(a.log)]
        if a.circle is not None:
            cmd += ["--circle", str(a.circle)]
        if a.goal is not None:
            cmd += ["--goal", a.goal]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            print(r.stderr, file=sys.stderr)
            return 1
        summary = json.loads(r.stdout)
    cfg = json.loads((Path(summary["run_dir"]) / "config.json").read_text())
    summary["control_period"] = float(cfg["sets"].get("control_period", 1e-3))
    f = figures(summary)
    load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    print(table(f, load))
    if summary.get("log"):
        f["from_log"] = log_figures(Path(summary["log"]))
        print("\nfrom the flight log:", json.dumps(f["from_log"]))
    if a.json:
        a.json.write_text(json.dumps({**f, "load_average": load}, indent=2))
    if a.plot:
        plot(f, a.plot, a.title)
    return 0


def plot(f: dict, path: Path, title: str) -> None:
    """Bar charts of the period-error and latency histograms (counts per bin)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hs = f.get("histograms") or {}
    names = [n for n in ("sensor_period_error", "sensor_to_command") if hs.get(n)]
    if not names:
        raise SystemExit("the run's summary has no histograms (a run before they existed)")
    fig, axes = plt.subplots(1, len(names), figsize=(5 * len(names), 3.2), squeeze=False)
    for ax, n in zip(axes[0], names, strict=True):
        e, c = hs[n]["edges_ms"], hs[n]["counts"]
        labels = [f"{e[i]:g}-{e[i + 1]:g}" for i in range(len(e) - 1)] + [f">{e[-1]:g}"]
        ax.bar(range(len(c)), c, color="#357")
        ax.set_yscale("log")
        ax.set_xticks(range(len(c)), labels, rotation=60, fontsize=7)
        ax.set_xlabel("ms")
        ax.set_ylabel("periods")
        ax.set_title(n.replace("_", " "), fontsize=9)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)


if __name__ == "__main__":
    sys.exit(main())
