"""CPU cost of one RK4 sub-step per run: gyrover.engine.step.BatchStep in SIMD lanes and
per run, against the Prop. 1 lane driver of simulate_batch (law + RK4 per step).

    python benchmarks/batch_step.py             # 1024 runs, one thread, CPU time

Ideal torque robot, upright starts rolling at 10 rad/s (no run ends), 10 ms control
period with max_step = 1 ms (10 sub-steps per step call); each figure is the best of 3
repetitions of 100 step calls (or one 1 s rollout), after a warm-up that compiles.
"""

from __future__ import annotations

import os
import time

import numba
import numpy as np

from gyrover import Params
from gyrover.control import get_controller
from gyrover.engine import simulate_batch
from gyrover.engine.step import BatchStep


def main() -> None:
    numba.set_num_threads(1)
    P = Params()
    n = 1024
    s0 = np.zeros((n, 8))
    s0[:, 3] = np.pi / 2
    s0[:, 7] = 10.0
    u = np.zeros((n, 2))
    print(f"load average {os.getloadavg()[0]:.2f}; {n} runs, 1 thread, CPU time")
    for lanes in (True, False):
        env = BatchStep("torque", plant_params=P.as_array(), n=n, control_period=0.01,
                        max_step=1e-3, threads=1, lanes=lanes)
        env.reset(s0)
        env.step(u)
        best = np.inf
        for _ in range(3):
            c0 = time.process_time()
            for _ in range(100):
                env.step(u)
            best = min(best, (time.process_time() - c0) / (100 * n * env.n_sub))
        print(f"BatchStep lanes={lanes}: {best * 1e9:.0f} ns per RK4 sub-step per run")
    c = get_controller("balance", "paper")
    simulate_batch(c, s0, engine="numba", plant_params=P.as_array(), duration=0.01)
    best = np.inf
    for _ in range(3):
        c0 = time.process_time()
        r = simulate_batch(c, s0, engine="numba", plant_params=P.as_array(), duration=1.0)
        best = min(best, (time.process_time() - c0) / (n * 1000))
    assert np.all(r.reason == "duration")
    print(f"simulate_batch Prop. 1 lanes: {best * 1e9:.0f} ns per step (law + RK4) per run")


if __name__ == "__main__":
    main()
