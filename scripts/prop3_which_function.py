"""Which elementary function decides whether Prop. 3 falls from the Fig. 6 start?

    PYTHONPATH=src python scripts/prop3_which_function.py

numpy engine, line/paper, start (0, 0.3), heading 0.5, upright, 40 s at 1 ms: the fall
time with gyrover's functions, and with one of them at a time replaced by numpy's.
"""

from __future__ import annotations

import math

import numpy as np

from gyrover import Params
from gyrover.control import geometry, get_controller
from gyrover.control import line as ln
from gyrover.scenario import load_scenario
from gyrover.sim import simulate_batch

S0 = np.array([[0.0, 0.3, 0.5, math.pi / 2, 0, 0, 0, 0]])
MODS = {"geometry": geometry, "line": ln}


def run() -> float:
    r = simulate_batch(get_controller("line", "paper"), S0, engine="numpy",
                       plant_params=Params().as_array(), ref=np.array([0.0, 0.0, 5.0, 0.0]),
                       duration=40.0, distance=load_scenario("line", "paper").task.distance)
    return float(r.t_fall[0])


def np_sin(x):
    return np.sin(x)


def np_cos(x):
    return np.cos(x)


SWAPS = {"atan2": ("atan2_k", np.arctan2), "hypot": ("hypot_k", np.hypot),
         "sin": ("sin_k", np_sin), "cos": ("cos_k", np_cos)}

print("gyrover's functions: t_fall", run())
for label, (name, fn) in SWAPS.items():
    saved = {m: getattr(mod, name) for m, mod in MODS.items() if hasattr(mod, name)}
    try:
        for m in saved:
            setattr(MODS[m], name, fn)
        print(f"numpy's {label} in {sorted(saved)}: t_fall", run())
    finally:
        for m, f in saved.items():
            setattr(MODS[m], name, f)
