"""The hardware-abstraction interface the sensor server owns, and the simulated robot.

:class:`Hardware` is the seam a driver for a real Gyrover implements (docs/system.md):
read the sensors and the estimator at a sample, apply a command within the actuator
limits, and let a period pass. :class:`SimulatedRobot` implements it with the simulated
hardware of ``realism=...`` (:mod:`gyrover.hardware`) through the offline engine's own
plant stages (:class:`gyrover.engine.stages.PlantStages`), called in its rollout's order
(observe; the law runs elsewhere; the hold ``on_sample``; then advance: RK4 sub-steps,
disturbances, the end check), so a lockstep run gives the offline trajectory bit for bit,
with either engine (tests/test_system_hardware.py, tests/test_system_live.py).

The robot has one body but two kinds of input: torques (eq. 1; the balance laws) and rate
commands (eq. 18 or the inner PI rate loops; the tracking laws). It keeps the longest
state of the two robots of its realism and steps the part the command's kind uses, so a
mode change from balance to position keeps the mechanical state and the motor torques.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np

from .._rng import seed_for
from ..engine import DEFAULT_BETA_MIN, Robot, ideal_robot
from ..engine.spec import R_DURATION
from ..engine.stages import PlantStages
from ..hardware.layout import E_GX, E_GY, E_GZ, E_TILT, H_EST_CAMK
from ..params import Params

__all__ = ["Hardware", "Reading", "SimulatedRobot", "HardwareError", "KINDS", "load_driver",
           "driver_class"]

KINDS = ("torque", "velocity")


class HardwareError(RuntimeError):
    """The hardware cannot do what was asked (unknown command kind, not finite...)."""


@dataclass
class Reading:
    """What the sensors and the estimator give at one sample."""

    estimate: np.ndarray  #: (8,) x, y, alpha, beta, gamma, alpha_dot, beta_dot, gamma_dot
    raw: dict[str, float] = field(default_factory=dict)  #: held raw readings
    camera_ok: bool = True
    dropout: bool = False


class Hardware(abc.ABC):
    """The robot as the sensor server sees it (real or simulated).

    Life cycle (the sensor server calls these; docs/system.md, "Writing a driver"):
    :meth:`open` (connect; motors off), :meth:`warm_up`, :meth:`arm` (motors enabled) just
    before the first period; then once per control period :meth:`sample`,
    :meth:`actuate`, :meth:`advance`; at the end, on an error and on a stop, always:
    :meth:`disarm` (the safe state: both motors off, drive and steering/tilt torque
    zero) and :meth:`close`. A driver raises :class:`HardwareError` for what it cannot do;
    an error in ``actuate`` makes the sensor server apply ``"off"`` for that period.
    A driver sets ``name`` and ``capabilities`` (which sensors exist, their rates).
    """

    control_period: float
    #: the driver's name (in the run's start event)
    name: str = "hardware"
    #: which sensors exist and their rates [Hz] (in the run's start event)
    capabilities: dict = {}
    #: the command kind applied last ("torque", "velocity", "off")
    kind: str = "off"

    def open(self) -> None:  # noqa: B027 - optional
        """Connect to the hardware (ports, boards); the motors stay off."""

    def arm(self) -> None:  # noqa: B027 - optional
        """Enable the motors; called once, just before the first period."""

    def disarm(self) -> None:  # noqa: B027 - optional
        """Enter the safe state: both motors off. Called at the end of every run, on an
        error and on a stop; must be safe to call more than once."""

    def close(self) -> None:  # noqa: B027 - optional
        """Disconnect (after :meth:`disarm`)."""

    def warm_up(self) -> None:  # noqa: B027 - optional
        """Prepare before the first period (the simulator compiles its stages)."""

    @abc.abstractmethod
    def sample(self, k: int, t: float) -> Reading:
        """Read every sensor and update the estimator for control sample ``k`` (time t)."""

    @abc.abstractmethod
    def actuate(self, t: float, kind: str, u: np.ndarray) -> np.ndarray:
        """Apply ``u`` (torque: u1, u2 [N m]; velocity: alpha_dot, gamma_dot commands
        [rad/s]; "off": motors off) within the limits; returns what is applied."""

    @abc.abstractmethod
    def advance(self, t: float) -> bool:
        """Let one control period pass (a simulator integrates it); False once down."""

    def set_camera(self, available: bool) -> None:  # noqa: B027 - optional
        """Whether camera fixes arrive (False: the estimator dead-reckons)."""

    def truth(self) -> np.ndarray | None:
        """The true state (8,) after the last hold, if the hardware knows it (simulation)."""
        return None

    @property
    def down(self) -> bool:
        """The robot lies on its side."""
        return False

    @property
    def fell(self) -> bool:
        """It lies on its side because it fell (not laid down); a driver that cannot tell
        says :attr:`down`."""
        return self.down


class SimulatedRobot(Hardware):
    name = "simulated"

    """:class:`Hardware` over the simulated robot of :mod:`gyrover.hardware` (or the
    ideal robot), stepped by the engine's own stages
    (:class:`gyrover.engine.stages.PlantStages`: observe, hold, advance).

    Parameters
    ----------
    robots : dict kind -> :class:`gyrover.engine.Robot`
        One robot per command kind, of the same realism (``build_robot(kind, realism)``).
    s0 : array (8,)
        Initial mechanical state.
    params : Params
        The plant's physical parameters.
    seed : int
        The run's seed (:func:`gyrover._rng.seed_for` ``(seed, 0)``, as ``simulate``).
    control_period, max_step, beta_min : float
        As in :func:`gyrover.engine.simulate`.
    engine : {"numpy", "numba"}
        How the stages run; both give the same bits.
    """

    def __init__(self, robots: dict[str, Robot], s0: np.ndarray, params: Params, *,
                 seed: int = 0, control_period: float = 1e-3, max_step: float = 1e-3,
                 beta_min: float = DEFAULT_BETA_MIN, engine: str = "numpy") -> None:
        if engine not in ("numpy", "numba"):
            raise ValueError(f"unknown engine {engine!r} (numpy or numba)")
        self.robots = robots
        self.engine = engine
        self.stages = {kind: PlantStages(rb, control_period=control_period,
                                         max_step=max_step, beta_min=beta_min, engine=engine)
                       for kind, rb in robots.items()}
        self.control_period = float(control_period)
        self.n_state = max(r.n_state for r in robots.values())
        r0 = next(iter(robots.values()))
        self._observer = self.stages[next(iter(robots))]
        self.hp = np.array(r0.hp, dtype=float)
        self._hw = self.hp.shape[0] > H_EST_CAMK  # the hardware layer (not the ideal robot)
        self._cam_gain = float(self.hp[H_EST_CAMK]) if self._hw else 0.0
        self.pp = params.as_array().astype(float)
        self.seed = seed_for(seed, 0)
        self.s = np.zeros(self.n_state)
        self.s[:8] = np.asarray(s0, dtype=float)[:8]
        self.em = np.zeros(r0.n_em)
        self.sh = np.zeros(8)
        self.u = np.zeros(2)
        self.kind = "off"
        self._down = False
        self._fell = False

    @classmethod
    def from_scenario(cls, sc, kinds: tuple[str, ...] = KINDS, engine: str = "numpy"
                      ) -> SimulatedRobot:
        """The robot of a resolved :class:`gyrover.scenario.Scenario` (its realism, start,
        parameters and seed), with both command kinds."""
        robots = {}
        for kind in kinds:
            if sc.realism is None:
                robots[kind] = ideal_robot(kind)
            else:
                from ..hardware import build_robot

                robots[kind] = build_robot(kind, sc.realism, sc.params)
        s = sc.sim
        return cls(robots, sc.s0, sc.params, seed=s.seed, control_period=s.control_period,
                   max_step=s.max_step, beta_min=s.beta_min, engine=engine)

    def warm_up(self) -> None:
        """Compile (or load from the engine's cache) every stage before the run starts,
        on copies: the robot's state does not change."""
        self._observer.observe(0.0, 0, self.s.copy(), self.hp.copy(), self.seed,
                               self.em.copy(), self.sh.copy())
        for kind, st in self.stages.items():
            n = self.robots[kind].n_state
            u = np.zeros(2)
            st.hold(0.0, self.s[:n].copy(), u, self.hp.copy())
            st.advance(0.0, self.s[:n].copy(), u, self.pp.copy(), self.hp.copy())

    # ------------------------------------------------------------------ Hardware
    def sample(self, k: int, t: float) -> Reading:
        self._observer.observe(t, k, self.s, self.hp, self.seed, self.em, self.sh)
        if not self._hw:  # the ideal robot: the exact state, no readings
            return Reading(self.sh.copy(), {})
        em = self.em
        raw = {"gyro_yaw": float(em[E_GZ]), "gyro_roll": float(em[E_GX]),
               "gyro_pitch": float(em[E_GY]), "tilt": float(em[E_TILT])}
        return Reading(self.sh.copy(), raw, camera_ok=self.hp[H_EST_CAMK] > 0)

    def actuate(self, t: float, kind: str, u: np.ndarray) -> np.ndarray:
        if kind not in (*self.robots, "off"):
            raise HardwareError(f"unknown command kind {kind!r}")
        u = np.array(u, dtype=float).reshape(2)
        if not np.all(np.isfinite(u)):
            raise HardwareError("command is not finite")
        if self._down:
            kind = "off"
        self.kind = kind
        if kind == "off":  # motors off: no torque
            self.u = np.zeros(2)
            return self.u.copy()
        n = self.robots[kind].n_state
        s_tmp = self.s[:n].copy()
        self.stages[kind].hold(t, s_tmp, u, self.hp)
        self.s[:n] = s_tmp
        self.u = u
        return u.copy()

    def disarm(self) -> None:
        self.kind, self.u = "off", np.zeros(2)

    def advance(self, t: float) -> bool:
        if self._down:
            return False
        kind = self.kind if self.kind != "off" else next(iter(self.robots))
        n = self.robots[kind].n_state
        u = self.u.copy() if self.kind != "off" else np.zeros(2)
        s_new = self.s[:n].copy()
        status = self.stages[kind].advance(t, s_new, u, self.pp, self.hp)
        if status == R_DURATION:
            self.s[:n] = s_new
            return True
        # as the offline engine: a fallen robot keeps its last valid state
        self._down = True
        self._fell = True
        return False

    def set_camera(self, available: bool) -> None:
        # the estimator applies no camera correction: dead reckoning (eq. 17) alone
        if self._hw:
            self.hp[H_EST_CAMK] = self._cam_gain if available else 0.0

    def truth(self) -> np.ndarray:
        return self.s[:8].copy()

    def lay_down(self) -> None:
        """Safe-stop's end: the robot rests on its side (motors off, not integrated)."""
        self._down = True

    @property
    def down(self) -> bool:
        return self._down

    @property
    def fell(self) -> bool:
        return self._fell


def load_driver(spec: str, scenario, engine: str = "numpy") -> Hardware:
    """The hardware of a run: ``"inproc"`` (the simulated robot, in the sensor server's
    process) or ``"python:MODULE:CLASS"``, a :class:`Hardware` subclass built by its
    ``from_scenario(scenario, engine=...)`` classmethod (a driver for a real robot, or a
    test's). Raises :class:`HardwareError` (one line) for a spec it cannot load."""
    return driver_class(spec).from_scenario(scenario, engine=engine)


def driver_class(spec: str) -> type[Hardware]:
    """The :class:`Hardware` class of a ``--hardware`` spec (see :func:`load_driver`),
    imported and checked, not built (building one may connect to a robot)."""
    if spec == "inproc":
        return SimulatedRobot
    kind, _, rest = spec.partition(":")
    mod_name, _, cls_name = rest.partition(":")
    if kind != "python" or not mod_name or not cls_name:
        raise HardwareError(f"hardware {spec!r}: expected inproc or python:MODULE:CLASS")
    import importlib

    try:
        cls = getattr(importlib.import_module(mod_name), cls_name)
    except (ImportError, AttributeError) as e:
        raise HardwareError(f"hardware {spec!r}: {e}") from None
    if not (isinstance(cls, type) and issubclass(cls, Hardware)):
        raise HardwareError(f"hardware {spec!r}: {cls_name} is not a Hardware driver")
    if not callable(getattr(cls, "from_scenario", None)):
        raise HardwareError(f"hardware {spec!r}: {cls_name} has no from_scenario classmethod")
    return cls
