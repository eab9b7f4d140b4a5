"""What a controller drives: the :class:`Robot` interface and the ideal robots.

A robot is a plant (its dynamics ``deriv``) with its actuators (``on_sample``, extra
state components), sensors and estimator (``observe``) and disturbances (``disturb``),
all kernels (:mod:`gyrover._jit`). The engine (:mod:`gyrover.engine.loop`) composes
them with a controller; :mod:`gyrover.hardware` builds the Sec. 7 robots, and a driver
for real hardware implements the same roles. Another plant (the full robot with its
flywheel) is another Robot: a longer state (``n_state``), its own ``deriv``; the first 8
components keep the meaning of :data:`gyrover.model.STATE_NAMES`, which the end check
(beta) and the trajectory columns read.

A robot may add to what the engine records and to how a run ends, both declared by name:
``output_names`` and an ``outputs`` kernel (signals recorded in the trajectory after the
disk's columns, with their smallest and largest values over the run), ``end_reasons``
and a ``check`` kernel (0, or the 1-based index of the reason that ends the run at this
sample). The disk robots declare none.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ._jit import kernel
from .model import N_STATE, SAD, SGD, UA, UG, torque_deriv_k, velocity_deriv_k

__all__ = ["Robot", "ideal_robot"]


@kernel
def _ideal_torque_deriv(pp, hp, s, u, ds):
    torque_deriv_k(pp, s, u, ds)


@kernel
def _ideal_velocity_deriv(pp, hp, s, u, ds):
    velocity_deriv_k(pp, s, u, ds)


@kernel
def _hold_nothing(t, s, u, hp):
    return


@kernel
def _hold_rates(t, s, u, hp):
    # eq. (18): the rates are the commands, exactly and at once
    s[SAD] = u[UA]
    s[SGD] = u[UG]


@kernel
def _observe_exact(t, k, s, hp, seed, em, sh):
    for j in range(N_STATE):
        sh[j] = s[j]


@kernel
def _no_disturbance(t0, t1, s, hp):
    return


@kernel
def _no_outputs(pp, hp, s, u, ds, out):  # never called: the robot declares no outputs
    return


@kernel
def _no_check(t, s, u, hp, out):  # never called: the robot declares no end reasons
    return 0


@dataclass(frozen=True)
class Robot:
    """What a controller drives: plant, actuators, sensors and estimator, as kernels.

    Attributes
    ----------
    name : str
        ``"ideal"`` or the realism setting that built it.
    kind : str
        The input the controller gives: ``"torque"`` (eq. 1) or ``"velocity"`` (eq. 18).
    deriv : kernel ``deriv(pp, hp, s, u, ds)``
        Continuous dynamics of the full state ``s`` (first 8 components:
        :data:`gyrover.model.STATE_NAMES`; further ones: actuator states) under the held
        command ``u``, with true parameters ``pp`` and hardware parameters ``hp``.
    on_sample : kernel ``on_sample(t, s, u, hp)``
        Applied right after the law at each control sample (e.g. the ideal rate servo).
    observe : kernel ``observe(t, k, s, hp, seed, em, sh)``
        Sensors and estimator: writes the controller's state estimate ``sh`` (8,) at
        sample ``k``; ``em`` is the estimator memory; ``seed`` the run's uint64 seed.
    disturb : kernel ``disturb(t0, t1, s, hp)``
        Instantaneous disturbances (pushes) falling in ``[t0, t1)``, applied to ``s``.
    hp : array
        Default hardware parameter vector.
    n_state, n_em : int
        Lengths of the full state and of the estimator memory.
    continuous_ok : bool
        Whether the robot can run under continuous control (``solve_ivp``).
    lanes : bool
        Declares that these kernels have a SIMD lane implementation in the lane driver
        (:mod:`gyrover.engine.lanes`); the driver is used when the controller declares
        it too.
    lane_block : str
        Names a hand-written lane form of this robot's plant step in
        :mod:`gyrover.engine.lanes`: ``"ideal_torque"``, the ideal torque plant's RK4 with
        the state in registers (:func:`~gyrover.engine.lanes.rk4_torque`), which the
        Prop. 1 block and BatchStep's lane step run; ``""`` (the default) none. Declared,
        because a robot of the same kind and state length may have other dynamics (the
        hardware robots declare ``lanes`` for the generic lane driver, not this).
    output_names : tuple of str
        Signals the robot adds to the trajectory (after ``t``, the 8 states, ``u1``,
        ``u2``), in the order ``outputs`` writes them.
    outputs : kernel ``outputs(pp, hp, s, u, ds, out)``
        Writes ``out[j]`` (signal ``output_names[j]``) of the state ``s`` under the held
        command ``u``; ``ds`` is a workspace of the shape of ``s`` (e.g. for ``deriv``).
        Evaluated at every control sample after the hold, and at the end of the run.
    end_reasons : tuple of str
        Ways a run of this robot can end besides the engine's own
        (:data:`gyrover.engine.spec.REASONS`).
    check : kernel ``check(t, s, u, hp, out) -> int``
        At every control sample, after the hold and ``outputs``: 0 to go on, or ``k``
        (1-based) to end the run here with reason ``end_reasons[k - 1]``.
    """

    name: str
    kind: str
    deriv: Callable
    on_sample: Callable = _hold_nothing
    observe: Callable = _observe_exact
    disturb: Callable = _no_disturbance
    hp: np.ndarray = field(default_factory=lambda: np.zeros(1))
    n_state: int = 8
    n_em: int = 1
    continuous_ok: bool = True
    lanes: bool = False
    lane_block: str = ""
    output_names: tuple[str, ...] = ()
    outputs: Callable = _no_outputs
    end_reasons: tuple[str, ...] = ()
    check: Callable = _no_check

    def __post_init__(self) -> None:
        names = tuple(self.output_names) + tuple(self.end_reasons)
        if len(set(self.output_names)) != len(self.output_names) or \
                len(set(self.end_reasons)) != len(self.end_reasons):
            raise ValueError(f"robot {self.name!r}: output and end reason names must be "
                             f"unique, got {names}")
        if self.output_names and self.outputs is _no_outputs:
            raise ValueError(f"robot {self.name!r} names outputs but has no outputs kernel")
        if self.end_reasons and self.check is _no_check:
            raise ValueError(f"robot {self.name!r} names end reasons but has no check kernel")

    def initial_state(self, s0: np.ndarray) -> np.ndarray:
        """Full state from the 8 mechanical components (actuator states start at 0)."""
        s0 = np.asarray(s0, dtype=float)
        out = np.zeros(s0.shape[:-1] + (self.n_state,))
        out[..., :8] = s0
        return out


#: The ideal robots, built once (their kernels are module-level, so they pickle by
#: reference and compile once per process).
_IDEAL = {
    "torque": Robot("ideal", "torque", _ideal_torque_deriv, lanes=True,
                    lane_block="ideal_torque"),
    "velocity": Robot("ideal", "velocity", _ideal_velocity_deriv, on_sample=_hold_rates,
                      lanes=True),
}


def ideal_robot(kind: str) -> Robot:
    """Exact state, no friction, instant actuators: eq. (1) or eq. (18) as they stand."""
    try:
        return _IDEAL[kind]
    except KeyError:
        raise ValueError(f"unknown plant kind {kind!r}") from None
