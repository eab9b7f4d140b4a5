"""The hardware layer: sensors, state estimator, actuators, friction, disturbances.

Sec. 7 of the paper runs the laws on the real Gyrover: an on-board computer sampling
its sensors, motors with limits and joint friction, a camera measuring position. This
package makes the simulated robot as honest, behind one switch::

    from gyrover.hardware import Realism, build_robot
    robot = build_robot("torque", Realism.preset("paper"))
    simulate(controller, s0, plant_params=P, robot=robot, hw_params=robot.hp, seed=1)

Every key is documented in ``docs/hardware.md``; ``Realism.preset("ideal")`` gives the
ideal behaviour of the earlier tasks bit for bit.
"""

from .robot import build_robot, read_sensors, replay_estimates
from .settings import PRESETS, SWITCHES, Realism, hp_vector, realism_keys

__all__ = ["Realism", "realism_keys", "build_robot", "hp_vector", "replay_estimates",
           "read_sensors", "PRESETS", "SWITCHES"]
