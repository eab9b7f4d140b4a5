"""CPU cost of the numpy reference engine on a few runs with realism=paper.

    python benchmarks/numpy_engine.py            # 4 runs x 1 s at 1 ms, best of 3
    PYTHONPATH=OTHER/src python benchmarks/numpy_engine.py   # another tree, side by side

On a handful of runs the numpy engine's time is the Python overhead of its kernel calls
per control sample, whatever the batch size: what `gyrover run --engine numpy` and the
bit-identity tests (tests/test_batch.py) pay. Prints CPU milliseconds per simulated
second for three laws on the paper hardware.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gyrover import Params
from gyrover._rng import seed_for
from gyrover.hardware import Realism, build_robot
from gyrover.scenario import load_scenario
from gyrover.sim import simulate_batch

CASES = (("position", "paper"), ("line", "improved"), ("balance", "lqr"))


def cost(task: str, law: str, n: int, duration: float, repeat: int) -> float:
    """Best CPU seconds per simulated second of ``n`` runs of ``task``/``law``."""
    sc = load_scenario(task, law)
    c = sc.controller
    s0 = np.repeat(sc.s0[None], n, 0)
    s0[:, 3] += np.linspace(-0.05, 0.05, n)
    rb = build_robot(c.plant, Realism.preset("paper"))
    kw = dict(plant_params=Params().as_array(), gains=c.gain_vector(sc.gains), ref=sc.ref,
              duration=duration, control_period=1e-3, distance=sc.task.distance,
              record_period=0.01, robot=rb, hw_params=rb.hp, seeds=seed_for(1, np.arange(n)))
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        simulate_batch(c, s0, engine="numpy", **kw)
        best = min(best, time.process_time() - t0)
    return best / duration


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    print(f"numpy engine, {a.runs} runs x {a.duration} s, realism=paper, CPU ms per "
          f"simulated second (best of {a.repeat}):")
    for task, law in CASES:
        ms = 1e3 * cost(task, law, a.runs, a.duration, a.repeat)
        print(f"  {task}/{law}: {ms:.0f}")


if __name__ == "__main__":
    main()
