"""The simulation engine: a robot (:class:`gyrover.robot.Robot`: a plant with its
actuators, sensors and disturbances) and a controller in a closed loop.

Layout (each module imports only those above it)::

    spec.py          BatchSpec (validated inputs), BatchResult / Result, end reasons
    ops.py, rk4.py   batch-agnostic primitives; one explicit RK from a tableau (RK4)
    loop.py          the closed loop written once: controller step, plant step
                     (hold + RK4 sub-steps + disturbances + end check), monitors, rollout
    numpy_driver.py  the loop over a whole batch in numpy (the reference)
    cache.py         on-disk cache of compiled engines keyed by every source file
    compiled.py      the loop compiled per run, threads over ranges of runs
    lanes.py         SIMD lanes for laws and robots that declare ``lanes = True``
    step.py          one control period for N runs under actions given from outside
                     (per-run clocks, reset/step masks; lanes where the robot has them):
                     what the Gymnasium envs step
    stages.py        the loop's stages for one run as entry points (observe, control,
                     hold, advance): the live system and the console's stand-in robot
    continuous.py    continuous control with solve_ivp
    simulate.py      simulate_batch / simulate

A run *ends* at the duration, at a fall (beta leaves ``(beta_min, pi - beta_min)``), when
its state stops being finite (reason ``non_finite``, not a fall), at a sample where the
robot's own ``check`` ends it (its ``end_reasons``: the full robot's lift-off, slip, tilt
range, tilt rate) or, with ``stop_at_goal``, at its goal; its state then freezes and the
reason is reported. A robot's ``output_names`` are further trajectory columns.
"""

from ..robot import Robot, ideal_robot
from .simulate import ENGINES, simulate, simulate_batch
from .spec import (
    COLUMNS,
    DEFAULT_BETA_MIN,
    REASONS,
    BatchResult,
    BatchSpec,
    Result,
    make_batch_spec,
)

__all__ = [
    "Robot", "ideal_robot", "simulate", "simulate_batch", "ENGINES", "COLUMNS",
    "DEFAULT_BETA_MIN", "REASONS", "BatchResult", "BatchSpec", "Result", "make_batch_spec",
]
