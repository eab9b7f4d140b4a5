"""Prop. 3 (line/paper) from the Fig. 6 start (0, 0.3), heading 0.5 rad, upright: when does
it fall, and how much does that depend on tiny changes of the start?

    PYTHONPATH=src python scripts/prop3_fall_sensitivity.py [duration] [step]

Runs the start and 15 copies with y0 moved by k * step (k = 1..15; default step 1e-9 m)
on the ideal robot, numba engine, 1 ms; prints each run's fall time (nan: still up).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from gyrover import Params
from gyrover.control import get_controller
from gyrover.scenario import load_scenario
from gyrover.sim import simulate_batch

duration = float(sys.argv[1]) if len(sys.argv) > 1 else 80.0
step = float(sys.argv[2]) if len(sys.argv) > 2 else 1e-9
s0 = np.repeat(np.array([[0.0, 0.3, 0.5, math.pi / 2, 0, 0, 0, 0]]), 16, 0)
s0[:, 1] += step * np.arange(16)
r = simulate_batch(get_controller("line", "paper"), s0, engine="numba",
                   plant_params=Params().as_array(), ref=np.array([0.0, 0.0, 5.0, 0.0]),
                   duration=duration, distance=load_scenario("line", "paper").task.distance)
print(f"t_fall [s] for y0 + k * {step:g} m, k = 0..15:", np.round(r.t_fall, 2).tolist())
print(f"fell within {duration:g} s: {int(r.fell.sum())}/16")
