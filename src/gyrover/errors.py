"""Exception types shared across the package (also importable from :mod:`gyrover`)."""

from __future__ import annotations

__all__ = ["SteadyMotionError"]


class SteadyMotionError(ValueError):
    """The operating point is not a steady motion (or not a valid state): raised by the
    linearisations of the disk (:func:`gyrover.linearize`) and of the full robot
    (:func:`gyrover.full.linearize.linearize_full`)."""
