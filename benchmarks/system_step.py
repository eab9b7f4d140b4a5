"""Compute cost of one live control period, in process (no bus, no clock).

    python benchmarks/system_step.py                       # balance/improved, paper, 1 kHz
    python benchmarks/system_step.py --task position --periods 5000 --engine numba
    GYROVER_CACHE_DIR=$(mktemp -d) python benchmarks/system_step.py --engine numba  # cold

What the sensor server and the controller compute per period of ``gyrover robot``:
:meth:`SimulatedRobot.sample` (sensors, estimator), :meth:`LawRunner.step` (the law),
:meth:`SimulatedRobot.actuate` (the hold) and :meth:`SimulatedRobot.advance` (RK4
sub-steps, disturbances, end check): the engine's stages
(:mod:`gyrover.engine.stages`) and the Python around them. Prints one Markdown row per
engine: the warm-up (compiling the stages, or loading them from the engine's cache: cold
with an empty ``GYROVER_CACHE_DIR``), then median, p99 and max per period [us]. A
benchmark figure, not an assertion; the load average is printed with it.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from gyrover.scenario import load_scenario
from gyrover.system.controller import LawRunner
from gyrover.system.hardware import SimulatedRobot


def per_period(sc, engine: str, periods: int) -> tuple[float, np.ndarray]:
    w0 = time.perf_counter()
    hw = SimulatedRobot.from_scenario(sc, engine=engine)
    lr = LawRunner(sc.controller, sc.params.as_array(), sc.controller.gain_vector(sc.gains),
                   sc.ref, engine)
    hw.warm_up()
    lr.warm_up(sc.s0[:8])
    warm = time.perf_counter() - w0
    T, kind = hw.control_period, sc.controller.plant
    out = np.empty(periods)
    for k in range(periods):
        t0 = time.perf_counter_ns()
        t = k * T
        r = hw.sample(k, t)
        hw.actuate(t, kind, lr.step(t, r.estimate))
        ok = hw.advance(t)
        out[k] = time.perf_counter_ns() - t0
        if not ok:
            return warm, out[: k + 1]
    return warm, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="balance")
    ap.add_argument("--controller", default="improved")
    ap.add_argument("--realism", default="paper")
    ap.add_argument("--periods", type=int, default=3000)
    ap.add_argument("--engine", action="append", choices=["numba", "numpy"])
    a = ap.parse_args()
    sc = load_scenario(a.task, a.controller, overrides={"realism": a.realism})
    print(f"{a.task}/{a.controller}, realism={a.realism}, control_period "
          f"{sc.sim.control_period * 1e3:g} ms, max_step {sc.sim.max_step * 1e3:g} ms, "
          f"load average {os.getloadavg()[0]:.1f}")
    print("| engine | warm-up [s] | periods | median [us] | p99 [us] | max [us] |")
    print("|---|---:|---:|---:|---:|---:|")
    for engine in a.engine or ["numba", "numpy"]:
        n = a.periods if engine == "numba" else min(a.periods, 500)
        warm, d = per_period(sc, engine, n)
        d = d / 1e3
        print(f"| {engine} | {warm:.1f} | {d.size} | {np.median(d):.1f} | "
              f"{np.percentile(d, 99):.1f} | {d.max():.1f} |")


if __name__ == "__main__":
    main()
