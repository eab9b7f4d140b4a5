"""Public facade of the simulation engine (:mod:`gyrover.engine`), kept for callers of
``gyrover.sim``: continuous or sampled control, fall detection, batches."""

from .engine import (
    COLUMNS,
    DEFAULT_BETA_MIN,
    REASONS,
    BatchResult,
    BatchSpec,
    Result,
    Robot,
    ideal_robot,
    make_batch_spec,
    simulate,
    simulate_batch,
)
from .engine.numpy_driver import rollout_numpy

__all__ = [
    "Result", "BatchResult", "BatchSpec", "Robot", "ideal_robot", "simulate",
    "simulate_batch", "make_batch_spec", "rollout_numpy", "COLUMNS", "DEFAULT_BETA_MIN",
    "REASONS",
]
