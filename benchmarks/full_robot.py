"""The full robot in the engine: cold compile of its per-run driver and its speed.

    python benchmarks/full_robot.py          # standstill LQR, 64 runs x 10 s
    python benchmarks/full_robot.py --runs 8 --duration 2

The cold compile is timed in a fresh subprocess with an empty JIT cache directory (its
first call: compile, no cache to load); the speed is the best of three calls after it, on
``numba.get_num_threads()`` threads. A control period is 1 ms with four RK4 sub-steps of
0.25 ms (the full robot's default max_step: the gimbal's nutation is fast).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

_COLD = """
import time, numpy as np
from gyrover.control import get_controller
from gyrover.full.control import lqr_gain
from gyrover.full.params import FullParams
from gyrover.full.robot import build_full_robot, initial_state
from gyrover.full.run import simulate_full
P = FullParams()
rb = build_full_robot(P, "lqr", K=lqr_gain(P))
s0 = initial_state(P, np.array([0, 0, 0, 1.6, 0, 0, 0, 0.0]))
t0 = time.perf_counter()
simulate_full(get_controller("stand", "lqr"), rb, s0, ctrl_params=P.disk_params().as_array(),
              duration=0.001, record_period=None)
print(time.perf_counter() - t0)
"""


def cold_compile() -> float:
    """Seconds of the first call in a fresh process with an empty cache."""
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, GYROVER_CACHE_DIR=d)
        out = subprocess.run([sys.executable, "-c", _COLD], env=env, check=True,
                             capture_output=True, text=True).stdout
    return float(out.split()[-1])


def speed(runs: int, duration: float) -> float:
    """Best of three wall times [s] of ``runs`` standstill-LQR runs of ``duration``."""
    from gyrover.control import get_controller
    from gyrover.full.control import lqr_gain
    from gyrover.full.params import FullParams
    from gyrover.full.robot import build_full_robot, initial_state
    from gyrover.full.run import simulate_full

    P = FullParams()
    rb = build_full_robot(P, "lqr", K=lqr_gain(P))
    s8 = np.zeros((runs, 8))
    s8[:, 3] = np.pi / 2 + np.linspace(-0.1, 0.1, runs)
    s0 = initial_state(P, s8)
    c = get_controller("stand", "lqr")
    kw = dict(ctrl_params=P.disk_params().as_array(), record_period=None)
    simulate_full(c, rb, s0[:1], duration=0.001, **kw)  # compile or load
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        simulate_full(c, rb, s0, duration=duration, **kw)
        best = min(best, time.perf_counter() - t0)
    return best


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=64)
    ap.add_argument("--duration", type=float, default=10.0)
    a = ap.parse_args()
    import numba

    jit = cold_compile()
    wall = speed(a.runs, a.duration)
    periods = a.runs * round(a.duration / 1e-3)
    print(json.dumps({
        "cpu": cpu_model(), "threads": numba.get_num_threads(),
        "cold_first_call_s": round(jit, 2), "runs": a.runs, "duration_s": a.duration,
        "wall_s": round(wall, 3), "control_periods_per_s": round(periods / wall),
        "rk4_substeps_per_s": round(4 * periods / wall),
    }, indent=1))


if __name__ == "__main__":
    main()
