"""Prop. 3 (line/paper) from the Fig. 6 start (0, 0.3), heading 0.5 rad, upright: when does
it fall, and how much does that depend on the last bit of the start?

    PYTHONPATH=src python scripts/prop3_fall_sensitivity.py [duration]

Runs the start and copies with y0 moved by k ulp (k = 1..8) on the ideal robot, numba
engine, 1 ms; prints each run's fall time (nan: still up at the end).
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
s = np.array([0.0, 0.3, 0.5, math.pi / 2, 0, 0, 0, 0])
s0 = np.repeat(s[None], 9, 0)
for k in range(1, 9):
    s0[k, 1] = 0.3 + k * math.ulp(0.3)
r = simulate_batch(get_controller("line", "paper"), s0, engine="numba",
                   plant_params=Params().as_array(), ref=np.array([0.0, 0.0, 5.0, 0.0]),
                   duration=duration, distance=load_scenario("line", "paper").task.distance)
print("t_fall [s] for y0 + k ulp, k = 0..8:", np.round(r.t_fall, 2).tolist())
