"""Hardware drivers for the tests, loaded as a user's driver is
(``gyrover robot --hardware python:drivers:BlindRobot``, with this folder on PYTHONPATH)."""

from __future__ import annotations

import os

from gyrover.system.hardware import SimulatedRobot


class BlindRobot(SimulatedRobot):
    """The simulated robot as a real robot's driver sees it: no true state (``truth()`` is
    None). Writes its life-cycle calls, one a line, to ``$GYROVER_TEST_DRIVER_LOG``."""

    name = "blind-simulated"
    capabilities = {"gyros_hz": 1000.0, "tilt_hz": 1000.0, "encoders_hz": 1000.0}

    def truth(self):
        return None

    def _say(self, what: str) -> None:
        with open(os.environ["GYROVER_TEST_DRIVER_LOG"], "a") as f:
            f.write(what + "\n")

    def open(self) -> None:
        self._say("open")

    def arm(self) -> None:
        self._say("arm")

    def disarm(self) -> None:
        super().disarm()
        self._say("disarm")

    def close(self) -> None:
        self._say("close")
