"""The tripod camera (Sec. 7.2): pixel-quantised position fixes at its frame rate, with its
latency, sent to the operator station's side (the communication server relays them to the
robot, as in the paper).

It exposes frame j at the first true-state sample with ``t >= j / camera_rate`` (in real
time the samples of the 50 Hz ``telemetry``, when the camera rate is at most that; else
every period's ``sim/truth``), computes
the pixel of the wheel centre's ground projection with the hardware layer's camera kernel
(:func:`gyrover.hardware.kernels.camera_reading_k`: the same pixels, noise and seed the
simulated estimator uses) and publishes the fix ``camera_latency`` later (simulation time
in lockstep; CLOCK_MONOTONIC in real time). ``python -m gyrover.system.camera CONFIG``.
"""

from __future__ import annotations

import math
import sys
import threading

import numpy as np

from .._rng import seed_for
from ..hardware import Realism, hp_vector
from ..hardware.kernels import camera_reading_k
from . import messages as M
from .config import load_config, scenario_of
from .runtime import Program

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    cfg = load_config((argv or sys.argv[1:])[0])
    prog = Program("camera", cfg)
    sc = scenario_of(cfg)
    realism = sc.realism if sc.realism is not None else Realism.preset("paper")
    hp = hp_vector(realism, sc.params)
    rate, lat = realism.camera_rate, realism.camera_latency
    seed = seed_for(sc.sim.seed, 0)
    R = sc.params.R
    pending: list[M.CameraFix] = []
    lock = threading.Lock()
    state = {"last": -1, "seen": False}

    def on_truth(m) -> None:
        if not isinstance(m, M.Truth):
            return
        state["seen"] = True
        if rate <= 0:
            return
        j = math.floor(m.t * rate + 1e-9)
        if j <= state["last"]:
            if j < state["last"] - 1:  # a restarted sensor server: numbering again from 0
                state["last"] = -1
            return
        state["last"] = j
        cb = math.cos(m.beta)
        X = m.x + R * math.sin(m.alpha) * cb
        Y = m.y - R * math.cos(m.alpha) * cb
        with np.errstate(over="ignore"):
            cx, cy, inside = camera_reading_k(X, Y, hp, seed, m.k)
        fix = M.CameraFix(frame=j, exposure_t=m.t, exposure_mono_ns=m.mono_ns, x=float(cx),
                          y=float(cy), in_view=bool(inside), t=m.t)
        with lock:
            pending.append(fix)
            if cfg.clock == "sim":  # deliver the frames whose latency has passed
                due = [f for f in pending if m.t >= f.exposure_t + lat - 1e-9]
                for f in due:
                    pending.remove(f)
                    f.t = m.t
                    prog.bus.put("camera/fix", f)

    def on_telemetry(m) -> None:
        if isinstance(m, M.Telemetry):
            on_truth(m.truth)

    if cfg.clock == "real" and rate <= M.TELEMETRY_HZ:
        # the 50 Hz telemetry carries the truth of its periods: enough for the frames (at
        # the default 25 Hz every exposure falls on one, the same fixes), and the 1 kHz
        # truth stream would cost this process a tenth of a core (docs/system.md)
        prog.bus.subscribe("telemetry", on_telemetry)
    else:  # lockstep: the truth stream is also the camera's clock
        prog.bus.subscribe("sim/truth", on_truth)
    prog.announce_ready(until=lambda: state["seen"])
    while not prog.wait(0.002):
        if cfg.clock != "real":
            continue
        now = M.now_ns()
        with lock:
            due = [f for f in pending if now >= f.exposure_mono_ns + lat * 1e9]
            for f in due:
                pending.remove(f)
        for f in due:
            prog.bus.put("camera/fix", f)
    prog.close()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
