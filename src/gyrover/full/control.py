"""The full robot's controllers and designs, under their former name: they live in
:mod:`gyrover.control.stand` (control laws live in ``control/`` whatever robot they
drive). Kept so that ``from gyrover.full.control import lqr_gain`` goes on working."""

from ..control.stand import (  # noqa: F401
    CONTROLLERS,
    LQRDesignError,
    NoGains,
    StandGains,
    TrackGains,
    closed_loop_eigenvalues,
    lqr_design,
    lqr_gain,
    tracking_schedule,
)

__all__ = ["CONTROLLERS", "LQRDesignError", "NoGains", "StandGains", "TrackGains",
           "closed_loop_eigenvalues", "lqr_design", "lqr_gain", "tracking_schedule"]
