"""The seam between the console and the robot: a telemetry source and a command sink.

The console's web app (:mod:`gyrover.system.console.app`) talks to the robot only
through an object with this interface; :class:`~gyrover.system.console.livesim.LiveSim`
is one (the simulator in a thread), a bridge to the on-board programs of issue 12 is
another.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol, runtime_checkable

from pydantic import BaseModel

__all__ = ["ConsoleBackend"]


@runtime_checkable
class ConsoleBackend(Protocol):
    """What the console needs from the robot.

    Attributes
    ----------
    run_dir : Path
        The directory of the current run; its parent holds the past runs. The console
        serves files only from below that parent.
    """

    run_dir: Path

    def latest(self) -> dict | None:
        """The newest telemetry sample (JSON-safe dict), or None before the first.

        Never blocks: the console polls it at its own rate (about 50 Hz), so a slow
        browser never slows the robot. Keys: ``t`` [s], ``x, y`` [m] (contact point A),
        ``alpha, beta, gamma`` [rad], ``alpha_dot, beta_dot, gamma_dot`` [rad/s],
        ``u1, u2`` (plant input), ``mode``, ``ended``, ``goal``, ``line``,
        ``waypoints``, ``camera``, ``stats``.
        """
        ...

    def submit(self, cmd: BaseModel, client: str = "console") -> dict:
        """Apply one validated command (:mod:`~gyrover.system.console.commands`) from the
        page ``client`` (one name per open page: its clock and its sequence); returns
        a JSON-safe reply; raises :class:`~gyrover.system.console.commands.CommandError`
        when it is refused (then nothing changed)."""
        ...

    def describe_params(self) -> dict:
        """Every run-time parameter: {group: {name: {value, description}}}."""
        ...

    def close(self) -> None:
        """Stop and close the log."""
        ...
