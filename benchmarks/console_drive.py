"""A scripted manual drive through the operator console, in headless Chromium.

Starts ``gyrover console`` (the stand-in live robot) or ``gyrover robot --open`` (the
on-board system, ``--robot``), opens the page with its token, and drives for
``--seconds`` with the on-screen joysticks (pointer drags) and the keyboard, as an
operator would: forward, turns left and right, reverse, let-go pauses (the dead-man
fallback to balance). It samples the page's frame rate and draw time every second,
downloads the flight log through the page, turns it into CSV with ``gyrover log
export``, and prints one JSON summary (the figures in docs/console.md come from it)::

    python benchmarks/console_drive.py --seconds 60 --out drive60 --screenshot docs/console.png
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ARGS = ["--no-sandbox", "--headless", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]

#: (seconds, speed stick y in [-1, 1], turn key or None): one lap of the pattern
PATTERN = [(4.0, 0.8, None), (3.0, 0.8, "KeyA"), (1.5, 0.0, None), (4.0, 0.6, "KeyD"),
           (3.0, 1.0, None), (1.5, 0.0, None), (3.0, -0.5, None), (2.0, 0.7, "KeyA")]


def start(kind: str, runs: Path) -> tuple[subprocess.Popen, str]:
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[1] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    if kind == "robot":
        # a 5 ms control period, as the system's own live tests use on a shared machine
        cmd = [sys.executable, "-m", "gyrover", "robot", "--open", "--clock", "real",
               "--duration", "900", "--set", "control_period=0.005",
               "--run-dir", str(runs / time.strftime("%Y%m%d-%H%M%S"))]
    else:
        cmd = [sys.executable, "-m", "gyrover", "console", "--port", "0", "--runs", str(runs)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                         env=env)
    for line in p.stdout:
        m = re.search(r"console: (\S+)", line)
        if m:
            return p, m.group(1)
    raise SystemExit("the console did not start")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--out", type=Path, default=None, help="directory for the log and its CSV")
    ap.add_argument("--screenshot", type=Path, default=None)
    ap.add_argument("--robot", action="store_true", help="drive the on-board system")
    a = ap.parse_args(argv)
    from playwright.sync_api import sync_playwright

    out = a.out or Path(tempfile.mkdtemp(prefix="console-drive-"))
    out.mkdir(parents=True, exist_ok=True)
    proc, url = start("robot" if a.robot else "console", out / "runs")
    fps, draw = [], []
    try:
        with sync_playwright() as pw:
            b = pw.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
            pg = b.new_page(viewport={"width": 1480, "height": 1000}, accept_downloads=True)
            pg.goto(url)

            def read(tid: str) -> str:
                return pg.get_by_test_id(tid).inner_text().strip()

            t_end = time.monotonic() + 300  # the on-board programs warm up first
            while read("role-readout") != "driver" or read("t-readout") == "-":
                if time.monotonic() > t_end:
                    raise SystemExit("no telemetry")
                time.sleep(0.2)
            box = pg.get_by_test_id("joystick-left").bounding_box()
            cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
            reach = box["height"] / 2 - 20
            t0 = time.monotonic()
            last_sample = t0
            i = 0
            while time.monotonic() - t0 < a.seconds:
                dur, speed, key = PATTERN[i % len(PATTERN)]
                i += 1
                if speed != 0.0:
                    pg.mouse.move(cx, cy)
                    pg.mouse.down()
                    pg.mouse.move(cx, cy - speed * reach, steps=4)
                if key:
                    pg.keyboard.down(key)
                seg_end = min(time.monotonic() + dur, t0 + a.seconds)
                while time.monotonic() < seg_end:
                    time.sleep(0.1)
                    if time.monotonic() - last_sample >= 1.0:
                        last_sample = time.monotonic()
                        try:
                            fps.append(float(read("fps-readout")))
                            draw.append(float(read("draw-readout")))
                        except ValueError:
                            pass
                if key:
                    pg.keyboard.up(key)
                if speed != 0.0:
                    pg.mouse.up()
            time.sleep(0.5)
            if a.screenshot:
                pg.screenshot(path=a.screenshot)
            faults, ended = read("faults-readout"), read("ended-readout")
            log = out / "log.mcap"
            try:
                with pg.expect_download(timeout=20000) as dl:
                    pg.get_by_test_id("download-log").click()
                dl.value.save_as(log)
            except Exception:  # noqa: BLE001 - the on-board run ended: its server is gone
                logs = sorted((out / "runs").glob("*/log.mcap"))
                if not logs:
                    raise
                log = logs[-1]
            b.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1] / "src"))
    r = subprocess.run([sys.executable, "-m", "gyrover", "log", "export", str(log), "--out",
                        str(out / "csv")], capture_output=True, text=True, env=env)
    if r.returncode != 0:
        print(r.stderr, file=sys.stderr)
        return 1
    cmds = list(csv.DictReader((out / "csv" / "supervisor_command.csv").open()))
    joy = [c for c in cmds if c.get("type") == "joystick"]
    traj = list(csv.DictReader((out / "csv" / "trajectory.csv").open()))
    path = sum(((float(p["x"]) - float(q["x"])) ** 2 + (float(p["y"]) - float(q["y"])) ** 2)
               ** 0.5 for p, q in zip(traj[1:], traj[:-1], strict=False))
    summary = {
        "seconds": a.seconds, "backend": "robot" if a.robot else "console",
        "fps_median": statistics.median(fps) if fps else None,
        "fps_min": min(fps) if fps else None,
        "draw_ms_median": statistics.median(draw) if draw else None,
        "joystick_commands": len(joy),
        "joystick_held": sum(1 for c in joy if c.get("deadman") == "True"),
        "trajectory_rows": len(traj), "path_m": round(path, 2),
        "heading_change_rad": round(float(traj[-1]["alpha"]) - float(traj[0]["alpha"]), 3)
        if traj else None,
        "faults": faults, "ended": ended, "csv": sorted(p.name for p in (out / "csv").iterdir()),
        "out": str(out),
    }
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
