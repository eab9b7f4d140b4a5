"""The loop's stages for one run, as entry points that a caller sequences itself.

For a loop that is not the engine's own rollout because its parts live apart: the live
system (:mod:`gyrover.system`) observes and steps the robot in the sensor server and runs
the law in the controller process, and the console's stand-in robot steps in real time.
They call the very kernels :func:`gyrover.engine.loop.bind` gives the engine's drivers:

* :class:`PlantStages` of a robot: ``observe`` (sensors, estimator), ``hold`` (the
  robot's ``on_sample`` latch of a command) and ``advance`` (RK4 sub-steps,
  disturbances in ``[t, t + Tc)``, end check) of :func:`gyrover.engine.loop.bind_plant`,
  and ``check``, the robot's own end check (its ``outputs`` and ``check`` kernels: the
  full robot's lift-off, slip, tilt range, tilt rate), which the rollout runs after the
  hold;
* :class:`ControlStages` of a controller: ``control`` (init when ``first``, then the
  law) of :func:`gyrover.engine.loop.bind_control`.

Arrays are those of one run, 1-D, updated in place. ``engine="numpy"`` runs the kernels
as numpy code on ``(n, 1)`` views of them (a batch of one, as the numpy driver runs a
batch), ``engine="numba"`` through compiled entry points (one per stage, cached on disk
by :mod:`gyrover.engine.cache`). Both give the bits of :func:`gyrover.engine.simulate`
when called in the rollout's order (tests/test_engine_stages.py)::

    observe(t, k, s, hp, seed, em, sh); control(t, k == 0, sh, ...u)   # controller step
    hold(t, s, u, hp)                                                   # plant step ...
    status = check(t, s, u, pp, hp)           # the robot's own ends: if non-zero, stop
    sn = s.copy(); status = advance(t, sn, u, pp, hp)  # ... s = sn only if status == 0
"""

from __future__ import annotations

import hashlib
import math
import threading
from collections.abc import Callable

import numpy as np
from numba import njit

from ..robot import Robot
from .cache import enable_cache, source_hash
from .compiled import _ref
from .entry import _call
from .loop import bind_control, bind_plant, unique_names
from .spec import DEFAULT_BETA_MIN, R_ROBOT, reasons_of

__all__ = ["PlantStages", "ControlStages", "ENGINES"]

ENGINES = ("numba", "numpy")

_LOCK = threading.Lock()
_BUILT: dict[str, tuple] = {}


def _check_engine(engine: str) -> None:
    if engine not in ENGINES:
        raise ValueError(f"unknown engine {engine!r} (numpy or numba)")


def _compiled(tag: str, kernels: tuple, build: Callable) -> tuple:
    """The compiled entries ``build()`` returns for ``kernels``, built once per process
    and cached on disk under the kernels' source hash."""
    name = tag + "_" + hashlib.sha256(" ".join(map(_ref, kernels)).encode()).hexdigest()[:16]
    with _LOCK:
        if name not in _BUILT:
            fns = build()
            key = source_hash(kernels)
            unique_names(kernels, *fns)
            for i, fn in enumerate(fns):
                enable_cache(fn, key, f"{name}_{i}")
            _BUILT[name] = fns
        return _BUILT[name]


def _build_plant(robot: Robot) -> tuple:
    plant = bind_plant(robot.deriv, robot.on_sample, robot.disturb)
    hold, advance, observe = plant.hold, plant.advance, robot.observe
    outputs, check = robot.outputs, robot.check
    has_check, has_out = bool(robot.end_reasons), bool(robot.output_names)

    @njit(nogil=True, error_model="numpy")
    def observe_1(t, k, s, hp, seed, em, sh):
        observe(t, k, s, hp, seed, em, sh)

    @njit(nogil=True, error_model="numpy")
    def hold_1(t, s, u, hp):
        hold(t, s, u, hp)

    @njit(nogil=True, error_model="numpy")
    def advance_1(t, s, u, pp, hp, n_sub, h, Tc, beta_min, K, tmp):
        return advance(t, s, u, pp, hp, n_sub, h, Tc, beta_min, K, tmp)

    @njit(nogil=True, error_model="numpy")
    def check_1(t, s, u, pp, hp, ds, out):
        if has_check:
            if has_out:
                outputs(pp, hp, s, u, ds, out)
            return check(t, s, u, hp, out)
        return 0

    return observe_1, hold_1, advance_1, check_1


def _build_control(law: Callable, init: Callable) -> tuple:
    control = bind_control(law, init)

    @njit(nogil=True, error_model="numpy")
    def control_1(t, first, sh, pc, g, ref, cs, u):
        control(t, first, sh, pc, g, ref, cs, u)

    return (control_1,)


def _col(a: np.ndarray) -> np.ndarray:
    return a[:, None]  # a view: the kernels write through it


class PlantStages:
    """The plant side of the loop for one run of ``robot``.

    Parameters
    ----------
    robot : Robot
    control_period, max_step, beta_min : float
        As for :func:`gyrover.engine.simulate` (``n_sub = ceil(Tc / max_step)`` RK4
        sub-steps of ``h = Tc / n_sub``).
    engine : {"numba", "numpy"}
    """

    def __init__(self, robot: Robot, *, control_period: float = 1e-3, max_step: float = 1e-3,
                 beta_min: float = DEFAULT_BETA_MIN, engine: str = "numba") -> None:
        _check_engine(engine)
        for name, v in (("control_period", control_period), ("max_step", max_step)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        self.robot = robot
        self.engine = engine
        self.control_period = float(control_period)
        self.n_sub = max(1, math.ceil(control_period / max_step - 1e-9))
        self.h = self.control_period / self.n_sub
        self.beta_min = float(beta_min)
        self._plant = bind_plant(robot.deriv, robot.on_sample, robot.disturb)
        ns = robot.n_state
        #: end reasons by code (:func:`gyrover.engine.spec.reasons_of`): what
        #: :meth:`advance` and :meth:`check` return
        self.reasons = reasons_of(robot)
        n_o = max(len(robot.output_names), 1)
        if engine == "numba":
            kernels = (robot.deriv, robot.on_sample, robot.observe, robot.disturb)
            if robot.end_reasons:
                kernels += (robot.outputs, robot.check)
            self._fn = _compiled("plant", kernels, lambda: _build_plant(robot))
            self._K, self._tmp = np.zeros((self._plant.stages, ns)), np.zeros(ns)
            self._out = np.zeros(n_o)
        else:
            self._fn = None
            self._K, self._tmp = np.zeros((self._plant.stages, ns, 1)), np.zeros((ns, 1))
            self._out = np.zeros((n_o, 1))

    def observe(self, t: float, k: int, s: np.ndarray, hp: np.ndarray, seed: np.uint64,
                em: np.ndarray, sh: np.ndarray) -> None:
        """Sensors and estimator at sample ``k`` (time ``t``): write the estimate ``sh``
        (8,) and the estimator memory ``em``; ``seed`` is the run's noise seed."""
        with np.errstate(all="ignore"):
            if self._fn is not None:
                _call(self._fn[0], float(t), int(k), s, hp, np.uint64(seed), em, sh)
            else:
                self.robot.observe(float(t), int(k), _col(s), _col(hp),
                                   np.asarray([seed], dtype=np.uint64), _col(em), _col(sh))

    def hold(self, t: float, s: np.ndarray, u: np.ndarray, hp: np.ndarray) -> None:
        """The robot's latch of the command ``u`` (2,) at time ``t`` (``on_sample``:
        limits, friction compensation, motor state), in place on ``s`` and ``u``."""
        with np.errstate(all="ignore"):
            if self._fn is not None:
                _call(self._fn[1], float(t), s, u, hp)
            else:
                self._plant.hold(float(t), _col(s), _col(u), _col(hp))

    def advance(self, t: float, s: np.ndarray, u: np.ndarray, pp: np.ndarray,
                hp: np.ndarray) -> int:
        """One control period from ``t`` under the held ``u``, in place on ``s``; returns
        the end code (0 running, 1 fell, 2 non_finite: ``s`` is then not a valid state)."""
        with np.errstate(all="ignore"):
            if self._fn is not None:
                return int(_call(self._fn[2], float(t), s, u, pp, hp, self.n_sub, self.h,
                                 self.control_period, self.beta_min, self._K, self._tmp))
            st = self._plant.advance(float(t), _col(s), _col(u), _col(pp), _col(hp),
                                     self.n_sub, self.h, self.control_period, self.beta_min,
                                     self._K, self._tmp)
        return int(np.asarray(st).reshape(-1)[0])

    def check(self, t: float, s: np.ndarray, u: np.ndarray, pp: np.ndarray,
              hp: np.ndarray) -> int:
        """The robot's own end check at time ``t``, on the held state ``s`` and command
        ``u`` (after :meth:`hold`, before :meth:`advance`, as the rollout runs it): its
        ``outputs``, then ``check``. Returns 0 to go on, else the end code ``R_ROBOT + k``
        of its ``k``-th end reason (name: ``reasons[code]``); the run then ends at ``t``,
        not advanced. Always 0 for a robot that declares no end reasons."""
        if not self.robot.end_reasons:
            return 0
        with np.errstate(all="ignore"):
            if self._fn is not None:
                code = int(_call(self._fn[3], float(t), s, u, pp, hp, self._tmp, self._out))
            else:
                out = self._out
                if self.robot.output_names:
                    self.robot.outputs(_col(pp), _col(hp), _col(s), _col(u), self._tmp, out)
                code = int(np.asarray(self.robot.check(float(t), _col(s), _col(u), _col(hp),
                                                       out)).reshape(-1)[0])
        return R_ROBOT + code if code else 0


class ControlStages:
    """The law side of the controller step for one run of ``controller``
    (:class:`gyrover.control.base.Controller`): :meth:`control`."""

    def __init__(self, controller, engine: str = "numba") -> None:
        _check_engine(engine)
        self.controller = controller
        self.engine = engine
        self._control = bind_control(controller.law, controller.init)
        self._fn = (_compiled("control", (controller.law, controller.init),
                              lambda: _build_control(controller.law, controller.init))
                    if engine == "numba" else None)

    def control(self, t: float, first: bool, sh: np.ndarray, pc: np.ndarray, g: np.ndarray,
                ref: np.ndarray, cs: np.ndarray, u: np.ndarray) -> None:
        """The law at time ``t`` on the estimate ``sh`` (8,): ``init`` of the memory
        ``cs`` first when ``first``, then the command ``u`` (2,); in place."""
        with np.errstate(all="ignore"):
            if self._fn is not None:
                _call(self._fn[0], float(t), bool(first), sh, pc, g, ref, cs, u)
            else:
                self._control(float(t), bool(first), _col(sh), _col(pc), _col(g), _col(ref),
                              _col(cs), _col(u))
