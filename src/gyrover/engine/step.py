"""One control period for N runs under actions given from outside the engine.

For sources of actions other than a compiled law: a Gymnasium vector environment, a
live controller process, a user's own loop. :class:`BatchStep` holds N runs of one
robot and advances all of them by one control period per :meth:`BatchStep.step` call,
in one compiled call (or in numpy, ``engine="numpy"``), through the plant step of
:mod:`gyrover.engine.loop` (hold, RK4 sub-steps, disturbances, end check): the same
kernels as :func:`gyrover.engine.simulate_batch`, so a law evaluated outside on the
observations reproduces a simulated rollout bit for bit (tests/test_engine_step.py).

    >>> from gyrover.engine.step import BatchStep              # doctest: +SKIP
    >>> env = BatchStep("torque", plant_params=Params().as_array(), n=64)
    >>> obs = env.reset(s0)                   # (N, 8): the robot's estimate at t = 0
    >>> state, obs, status = env.step(u)      # u (N, 2); status (N,) int

``status`` per run: 0 running, 1 fell, 2 non_finite (:data:`gyrover.engine.spec.REASONS`
codes); an ended run keeps its last valid state and ignores further actions until it is
reset (:meth:`BatchStep.reset` with a mask). Observations come from the robot's
``observe`` kernel (sensors and estimator; the exact state for the ideal robot) at the
new sample, with each run's seed and estimator memory.
"""

from __future__ import annotations

import hashlib
import threading

import numpy as np
from numba import carray, njit

from .._rng import seed_for
from ..robot import Robot, ideal_robot
from .cache import enable_cache, source_hash
from .compiled import _ptr, _ref
from .entry import _call
from .loop import bind_plant
from .spec import DEFAULT_BETA_MIN, R_DURATION, _rows

__all__ = ["BatchStep"]

_LOCK = threading.Lock()
_STEPPERS: dict[str, tuple] = {}


def _compiled_step(robot: Robot):
    kernels = (robot.deriv, robot.on_sample, robot.observe, robot.disturb)
    tag = hashlib.sha256(" ".join(map(_ref, kernels)).encode()).hexdigest()[:16]
    with _LOCK:
        if tag in _STEPPERS:
            return _STEPPERS[tag]
        fns = _build(bind_plant(robot.deriv, robot.on_sample, robot.disturb), robot.observe)
        key = source_hash(kernels)
        enable_cache(fns[0], key, "step_" + tag)
        enable_cache(fns[1], key, "observe_" + tag)
        _STEPPERS[tag] = fns
        return fns


def _build(plant, observe):
    plant_step = plant.plant_step
    n_stages = plant.stages

    @njit(nogil=True, error_model="numpy")
    def step_batch(S, U, PP, HP, SEED, EM, SH, active, t, k, n_sub, h, Tc, beta_min,
                   o_status):
        t1 = (k + 1) * Tc  # the next sample's time, as the rollout computes it
        n, ns = S.shape
        W = np.zeros((2 + n_stages) * ns + 2)
        sn = carray(_ptr(W, 0), ns)
        tmp = carray(_ptr(W, ns), ns)
        K = carray(_ptr(W, 2 * ns), (n_stages, ns))
        u = carray(_ptr(W, (2 + n_stages) * ns), 2)
        for i in range(n):
            if not active[i]:
                continue
            for j in range(ns):
                sn[j] = S[i, j]
            u[0] = U[i, 0]
            u[1] = U[i, 1]
            status = plant_step(t, sn, u, PP[i], HP[i], n_sub, h, Tc, beta_min, K, tmp)
            U[i, 0] = u[0]  # the command as applied (after the robot's hold)
            U[i, 1] = u[1]
            o_status[i] = status
            if status == R_DURATION:
                for j in range(ns):
                    S[i, j] = sn[j]
                observe(t1, k + 1, S[i], HP[i], SEED[i], EM[i], SH[i])
            else:
                active[i] = False
        W[0] = 0.0

    @njit(nogil=True, error_model="numpy")
    def observe_batch(S, HP, SEED, EM, SH, mask, t, k):
        for i in range(S.shape[0]):
            if mask[i]:
                observe(t, k, S[i], HP[i], SEED[i], EM[i], SH[i])

    return step_batch, observe_batch


class BatchStep:
    """N runs of one robot, stepped one control period at a time by external actions.

    Parameters
    ----------
    robot : Robot or {"torque", "velocity"}
        The robot (a kind names the ideal robot of :func:`gyrover.robot.ideal_robot`).
    plant_params : array, (5,) or (N, 5)
        True physical parameters (m, R, Ix, Iz, g).
    n : int
        Number of runs (environments).
    hw_params : array, optional
        Hardware parameters (default ``robot.hp``), (n_hp,) or (N, n_hp).
    seeds : array of uint64, optional
        Per-run seeds of the sensor noise (default ``seed_for(0, i)``).
    control_period, max_step, beta_min : float
        As for :func:`gyrover.engine.simulate_batch`.
    engine : {"numba", "numpy"}
    """

    def __init__(self, robot: Robot | str, *, plant_params: np.ndarray, n: int,
                 hw_params: np.ndarray | None = None, seeds: np.ndarray | None = None,
                 control_period: float = 1e-3, max_step: float = 1e-3,
                 beta_min: float = DEFAULT_BETA_MIN, engine: str = "numba") -> None:
        if engine not in ("numba", "numpy"):
            raise ValueError(f"unknown engine {engine!r} (numpy or numba)")
        if not (np.isfinite(control_period) and control_period > 0):
            raise ValueError("control_period must be > 0")
        if not (np.isfinite(max_step) and max_step > 0):
            raise ValueError("max_step must be > 0")
        if int(n) < 1:
            raise ValueError(f"n must be >= 1, got {n!r}")
        self.robot = ideal_robot(robot) if isinstance(robot, str) else robot
        self.n = int(n)
        self.engine = engine
        self.pp = _rows(plant_params, self.n, "plant_params")
        if self.pp.shape[1] != 5 or not np.all(np.isfinite(self.pp)):
            raise ValueError("plant_params rows must have 5 finite entries (m, R, Ix, Iz, g)")
        self.hp = _rows(self.robot.hp if hw_params is None else hw_params, self.n, "hw_params")
        sd = seed_for(0, np.arange(self.n)) if seeds is None else seeds
        self.seed = np.array(np.broadcast_to(np.asarray(sd, dtype=np.uint64), (self.n,)))
        self.n_sub = max(1, int(np.ceil(control_period / max_step - 1e-9)))
        self.control_period = float(control_period)
        self.h = self.control_period / self.n_sub
        self.beta_min = float(beta_min)
        self.state = np.zeros((self.n, self.robot.n_state))
        self.em = np.zeros((self.n, self.robot.n_em))
        self.obs = np.zeros((self.n, 8))
        self.status = np.zeros(self.n, dtype=np.int64)
        self.k = 0
        self._fn = _compiled_step(self.robot) if engine == "numba" else None
        if engine == "numpy":
            self._plant = bind_plant(self.robot.deriv, self.robot.on_sample,
                                     self.robot.disturb)

    @property
    def t(self) -> float:
        """Time of the current sample [s]."""
        return self.k * self.control_period

    def reset(self, s0: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """Start the runs in ``mask`` (default all) from ``s0`` ((N, 8) or (N, n_state)
        rows; the rows of the other runs are ignored) at the current sample: estimator
        memory cleared, status 0. Returns the observations (N, 8)."""
        s0 = np.atleast_2d(np.asarray(s0, dtype=float))
        if s0.shape[1] == 8 and self.robot.n_state != 8:
            s0 = self.robot.initial_state(s0)
        if s0.shape != self.state.shape:
            raise ValueError(f"s0 must have shape ({self.n}, 8) or {self.state.shape}, "
                             f"got {s0.shape}")
        m = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if not np.all(np.isfinite(s0[m])):
            raise ValueError("s0 must be finite")
        self.state[m] = s0[m]
        self.em[m] = 0.0
        self.status[m] = R_DURATION
        self._observe(m)
        return self.obs.copy()

    def _observe(self, m: np.ndarray) -> None:
        if self._fn is not None:
            _call(self._fn[1], self.state, self.hp, self.seed, self.em, self.obs,
                  np.ascontiguousarray(m), self.t, self.k)
            return
        i = np.flatnonzero(m)
        T = lambda a: np.ascontiguousarray(a[i].T)  # noqa: E731
        S, HP, EM, SH = T(self.state), T(self.hp), T(self.em), T(self.obs)
        with np.errstate(all="ignore"):
            self.robot.observe(self.t, self.k, S, HP, self.seed[i], EM, SH)
        self.em[i], self.obs[i] = EM.T, SH.T

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every running run one control period under ``actions`` (N, 2), held.

        Returns ``(state, obs, status)``: full states (N, n_state), observations at the
        new sample (N, 8), and end codes (N,) (0 running, 1 fell, 2 non_finite).
        ``actions`` is not modified; :attr:`applied` holds the commands as the robot's
        hold applied them (torque limits, friction compensation).
        """
        u = np.array(np.broadcast_to(np.asarray(actions, dtype=float), (self.n, 2)))
        active = self.status == R_DURATION
        if self._fn is not None:
            status = np.zeros(self.n, dtype=np.int64)
            with np.errstate(all="ignore"):
                _call(self._fn[0], self.state, u, self.pp, self.hp, self.seed, self.em,
                      self.obs, active, self.t, self.k, self.n_sub, self.h,
                      self.control_period, self.beta_min, status)
            self.status = np.where(self.status == R_DURATION, status, self.status)
        else:
            self._step_numpy(u, active)
        self.applied = u
        self.k += 1
        return self.state.copy(), self.obs.copy(), self.status.copy()

    def _step_numpy(self, u: np.ndarray, active: np.ndarray) -> None:
        i = np.flatnonzero(active)
        sn = np.ascontiguousarray(self.state[i].T)
        U = np.ascontiguousarray(u[i].T)
        K = np.zeros((self._plant.stages,) + sn.shape)
        tmp = np.zeros_like(sn)
        with np.errstate(all="ignore"):
            st = self._plant.plant_step(self.t, sn, U, np.ascontiguousarray(self.pp[i].T),
                                        np.ascontiguousarray(self.hp[i].T), self.n_sub,
                                        self.h, self.control_period, self.beta_min, K, tmp)
        st = np.broadcast_to(st, i.shape)
        u[i] = U.T
        ok = i[st == R_DURATION]
        self.state[ok] = sn.T[st == R_DURATION]
        self.status[i] = st
        self.k += 1  # observe at the new sample, then undo (step() advances k)
        self._observe(np.isin(np.arange(self.n), ok))
        self.k -= 1
