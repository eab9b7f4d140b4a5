"""The hardware-abstraction interface the sensor server owns, and the simulated robot.

:class:`Hardware` is the seam a driver for a real Gyrover implements (docs/system.md):
read the sensors and the estimator at a sample, apply a command within the actuator
limits, and let a period pass. :class:`SimulatedRobot` implements it with the simulated
hardware of ``realism=...`` (:mod:`gyrover.hardware`): the very kernels of the offline
engine (:func:`gyrover.sim.rollout_numpy`), called in its order (observe; the law runs
elsewhere; the sample hold ``on_sample``; RK4 sub-steps; disturbances; the fall check), so a
lockstep run gives the offline trajectory bit for bit (tests/test_system.py).

The robot has one body but two kinds of input: torques (eq. 1; the balance laws) and rate
commands (eq. 18 or the inner PI rate loops; the tracking laws). It keeps the longest
state of the two robots of its realism and steps the part the command's kind uses, so a
mode change from balance to position keeps the mechanical state and the motor torques.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field

import numpy as np

from .._rng import seed_for
from ..hardware.layout import E_GX, E_GY, E_GZ, E_TILT, H_EST_CAMK
from ..params import Params
from ..sim import DEFAULT_BETA_MIN, Robot, _rk4, ideal_robot

__all__ = ["Hardware", "Reading", "SimulatedRobot", "HardwareError", "KINDS"]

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

    A driver for real hardware implements these five methods; the sensor server calls
    them once per control period, in this order: :meth:`sample`, then (when a command
    arrived or the safety law decided) :meth:`actuate`, then :meth:`advance`.
    """

    control_period: float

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


class SimulatedRobot(Hardware):
    """:class:`Hardware` over the simulated robot of :mod:`gyrover.hardware` (or the
    ideal robot), with the offline engine's semantics.

    Parameters
    ----------
    robots : dict kind -> :class:`gyrover.sim.Robot`
        One robot per command kind, of the same realism (``build_robot(kind, realism)``).
    s0 : array (8,)
        Initial mechanical state.
    params : Params
        The plant's physical parameters.
    seed : int
        The run's seed (:func:`gyrover._rng.seed_for` ``(seed, 0)``, as ``simulate``).
    control_period, max_step, beta_min : float
        As in :func:`gyrover.sim.simulate`.
    """

    def __init__(self, robots: dict[str, Robot], s0: np.ndarray, params: Params, *,
                 seed: int = 0, control_period: float = 1e-3, max_step: float = 1e-3,
                 beta_min: float = DEFAULT_BETA_MIN, engine: str = "numpy") -> None:
        if engine not in ("numpy", "numba"):
            raise ValueError(f"unknown engine {engine!r} (numpy or numba)")
        self.robots = robots
        self.engine = engine
        self._mod = None
        if engine == "numba":
            from .compiled import robot_module

            self._mod = robot_module(robots)
        self.control_period = float(control_period)
        self.n_sub = max(1, math.ceil(control_period / max_step - 1e-9))
        self.h = control_period / self.n_sub
        self.beta_min = float(beta_min)
        self.n_state = max(r.n_state for r in robots.values())
        r0 = next(iter(robots.values()))
        self.observe = r0.observe
        self.hp = np.array(r0.hp, dtype=float)[:, None]
        self._hw = self.hp.shape[0] > H_EST_CAMK  # the hardware layer (not the ideal robot)
        self._cam_gain = float(self.hp[H_EST_CAMK, 0]) if self._hw else 0.0
        self.pp = params.as_array()[:, None]
        self.seed = seed_for(seed, 0)[None]
        self.s = np.zeros((self.n_state, 1))
        self.s[:8, 0] = np.asarray(s0, dtype=float)[:8]
        self.em = np.zeros((r0.n_em, 1))
        self.sh = np.zeros((8, 1))
        self.u = np.zeros((2, 1))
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
        """Compile (or load from numba's cache) every entry before the run starts, on
        copies: the robot's state does not change."""
        if self._mod is None:
            return
        m = self._mod
        with np.errstate(all="ignore"):
            m.observe(0.0, 0, self.s[:, 0].copy(), self.hp[:, 0].copy(), self.seed[0],
                      self.em[:, 0].copy(), self.sh[:, 0].copy())
            for kind, rb in self.robots.items():
                n = rb.n_state
                u = np.zeros(2)
                getattr(m, f"hold_{kind}")(0.0, self.s[:n, 0].copy(), u, self.hp[:, 0].copy())
                getattr(m, f"advance_{kind}")(self.pp[:, 0], self.hp[:, 0].copy(),
                                              self.s[:n, 0].copy(), u, self.n_sub, self.h, 0.0,
                                              self.control_period, np.empty(n))

    # ------------------------------------------------------------------ Hardware
    def sample(self, k: int, t: float) -> Reading:
        with np.errstate(all="ignore"):
            if self._mod is not None:
                self._mod.observe(t, k, self.s[:, 0], self.hp[:, 0], self.seed[0],
                                  self.em[:, 0], self.sh[:, 0])
            else:
                self.observe(t, k, self.s, self.hp, self.seed, self.em, self.sh)
        if not self._hw:  # the ideal robot: the exact state, no readings
            return Reading(self.sh[:, 0].copy(), {})
        em = self.em[:, 0]
        raw = {"gyro_yaw": float(em[E_GZ]), "gyro_roll": float(em[E_GX]),
               "gyro_pitch": float(em[E_GY]), "tilt": float(em[E_TILT])}
        return Reading(self.sh[:, 0].copy(), raw, camera_ok=self.hp[H_EST_CAMK, 0] > 0)

    def actuate(self, t: float, kind: str, u: np.ndarray) -> np.ndarray:
        if kind not in (*self.robots, "off"):
            raise HardwareError(f"unknown command kind {kind!r}")
        u = np.asarray(u, dtype=float).reshape(2, 1)
        if not np.all(np.isfinite(u)):
            raise HardwareError("command is not finite")
        if self._down:
            kind = "off"
        self.kind = kind
        if kind == "off":  # motors off: no torque
            self.u = np.zeros((2, 1))
            return self.u[:, 0].copy()
        rb = self.robots[kind]
        n = rb.n_state
        s_tmp, u_new = self.s[:n].copy(), u.copy()
        with np.errstate(all="ignore"):
            if self._mod is not None:
                getattr(self._mod, f"hold_{kind}")(t, s_tmp[:, 0], u_new[:, 0], self.hp[:, 0])
            else:
                rb.on_sample(t, s_tmp, u_new, self.hp)
        self.s[:n] = s_tmp
        self.u = u_new
        return u_new[:, 0].copy()

    def advance(self, t: float) -> bool:
        if self._down:
            return False
        kind = self.kind if self.kind != "off" else next(iter(self.robots))
        rb = self.robots[kind]
        n = rb.n_state
        u = self.u if self.kind != "off" else np.zeros((2, 1))
        s = self.s[:n].copy()
        if self._mod is not None:
            s_new = np.empty_like(s)
            getattr(self._mod, f"advance_{kind}")(self.pp[:, 0], self.hp[:, 0], s[:, 0],
                                                   u[:, 0].copy(), self.n_sub, self.h, t,
                                                   self.control_period, s_new[:, 0])
            return self._check(n, s_new)
        k1, k2, k3, k4 = (np.empty_like(s) for _ in range(4))
        s_new = s
        with np.errstate(all="ignore"):
            for _ in range(self.n_sub):
                s_new = _rk4(rb.deriv, self.pp, self.hp, s_new, u, self.h, k1, k2, k3, k4)
            rb.disturb(t, t + self.control_period, s_new, self.hp)
        return self._check(n, s_new)

    def _check(self, n: int, s_new: np.ndarray) -> bool:
        ok = bool(self.beta_min < s_new[3, 0] < math.pi - self.beta_min)
        ok &= bool(np.all(np.isfinite(s_new)))
        if ok:
            self.s[:n] = s_new
        else:  # as the offline engine: a fallen robot keeps its last valid state
            self._down = True
            self._fell = True
        return ok

    def set_camera(self, available: bool) -> None:
        # the estimator applies no camera correction: dead reckoning (eq. 17) alone
        if self._hw:
            self.hp[H_EST_CAMK, 0] = self._cam_gain if available else 0.0

    def truth(self) -> np.ndarray:
        return self.s[:8, 0].copy()

    def lay_down(self) -> None:
        """Safe-stop's end: the robot rests on its side (motors off, not integrated)."""
        self._down = True

    @property
    def down(self) -> bool:
        return self._down

    @property
    def fell(self) -> bool:
        return self._fell
