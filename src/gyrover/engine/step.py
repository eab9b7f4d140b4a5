"""One control period for N runs under actions given from outside the engine.

For sources of actions other than a compiled law: a Gymnasium vector environment
(:mod:`gyrover.interop.gym_env`), a live controller process, a user's own loop.
:class:`BatchStep` holds N runs of one robot and advances all of them by one control
period per :meth:`BatchStep.step` call, in one compiled call over all runs (on
``threads`` threads over disjoint ranges of runs; or in numpy, ``engine="numpy"``),
through the plant step of :mod:`gyrover.engine.loop` (hold, RK4 sub-steps,
disturbances, end check): the same kernels as :func:`gyrover.engine.simulate_batch`,
so a law evaluated outside on the observations reproduces a simulated rollout bit for
bit (tests/test_engine_step.py).

    >>> from gyrover.engine.step import BatchStep              # doctest: +SKIP
    >>> env = BatchStep("torque", plant_params=Params().as_array(), n=64)
    >>> obs = env.reset(s0)                   # (N, 8): the robot's estimate at t = 0
    >>> state, obs, status = env.step(u)      # u (N, 2); status (N,) int

Every run has its own clock: sample index :attr:`BatchStep.k` (N,), time ``k Tc``;
:meth:`BatchStep.reset` (all runs, or those of a mask, e.g. a vector env's autoreset)
restarts a run at ``k = 0`` with cleared estimator memory and, optionally, a new seed,
so a run reset at any time is the same run as one started fresh.

``status`` per run: 0 running, 1 fell, 2 non_finite, and for a robot that declares end
reasons of its own (the full robot's lift-off, slip, tilt range, tilt rate)
``R_ROBOT + k`` for its ``k``-th (:data:`gyrover.engine.spec.REASONS` codes;
:attr:`BatchStep.reasons` names every code, :attr:`BatchStep.end_reason` each run's).
Each step runs the loop's plant half in the rollout's order (:func:`gyrover.engine.loop.bind`):
the robot's hold of the action, which is committed to the run's state; then, if the
robot declares end reasons, its ``outputs`` and ``check`` kernels on the held state and
command, which may end the run at this sample (time ``k Tc``, not advanced: ``k`` stays,
as the rollout's ``t_end``); else the RK4 sub-steps, disturbances and the fall check. As
in :func:`~gyrover.engine.simulate_batch`, an ended run keeps its last valid state in
:attr:`BatchStep.state` (the held state of its last sample) and ignores further actions
until it is reset; :attr:`BatchStep.end_state` holds the state at the end of its last
control period (for a fall, past the threshold: what a Gymnasium terminal observation
shows; for a robot's own end, the held state that ended it). Observations come from the
robot's ``observe`` kernel (sensors and estimator; the exact state for the ideal robot) at
the new sample, with each run's seed and estimator memory; a run that fell is observed in
its end state, a non-finite one, or one its robot ended, keeps its last observation.
"""

from __future__ import annotations

import hashlib
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import carray, njit

from .._rng import seed_for
from ..robot import Robot, ideal_robot
from .cache import enable_cache, source_hash
from .compiled import _ptr, _ref
from .entry import _call
from .lanes import lane_step_engine
from .loop import bind_plant, unique_names
from .spec import DEFAULT_BETA_MIN, R_DURATION, R_FELL, R_NON_FINITE, R_ROBOT, _rows, reasons_of

__all__ = ["BatchStep"]

_LOCK = threading.Lock()
_STEPPERS: dict[str, tuple] = {}
#: Fewest runs per thread worth a thread (below, one call steps all runs).
MIN_RUNS_PER_THREAD = 32


def _split(n: int, parts: int) -> list[tuple[int, int]]:
    """``parts`` contiguous ranges covering ``0 .. n - 1`` (fewer if n is smaller)."""
    edges = np.linspace(0, n, min(parts, n) + 1).astype(np.int64)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def _checks(robot: Robot) -> tuple:
    """The robot's end check and outputs (what it reads) when it declares end reasons."""
    return (robot.outputs, robot.check) if robot.end_reasons else ()


def _compiled_step(robot: Robot):
    kernels = (robot.deriv, robot.on_sample, robot.observe, robot.disturb) + _checks(robot)
    tag = hashlib.sha256(" ".join(map(_ref, kernels)).encode()).hexdigest()[:16]
    with _LOCK:
        if tag in _STEPPERS:
            return _STEPPERS[tag]
        fns = _build(bind_plant(robot.deriv, robot.on_sample, robot.disturb), robot.observe,
                     robot.outputs, robot.check, len(robot.output_names),
                     bool(robot.end_reasons))
        key = source_hash(kernels)
        unique_names(kernels, *fns)
        enable_cache(fns[0], key, "step_" + tag)
        enable_cache(fns[1], key, "observe_" + tag)
        _STEPPERS[tag] = fns
        return fns


def _build(plant, observe, outputs, check, n_out: int, has_check: bool):
    hold, advance = plant.hold, plant.advance
    n_stages = plant.stages
    has_out = n_out > 0
    n_o = max(n_out, 1)  # the outputs' workspace (one unused entry when there are none)

    @njit(nogil=True, error_model="numpy")
    def step_range(i_lo, i_hi, S, U, PP, HP, SEED, EM, SH, active, K, n_sub, h, Tc,
                   beta_min, o_status, o_end):
        ns = S.shape[1]
        W = np.zeros((2 + n_stages) * ns + 2 + n_o)
        sn = carray(_ptr(W, 0), ns)
        tmp = carray(_ptr(W, ns), ns)
        Kw = carray(_ptr(W, 2 * ns), (n_stages, ns))
        u = carray(_ptr(W, (2 + n_stages) * ns), 2)
        out = carray(_ptr(W, (2 + n_stages) * ns + 2), n_o)
        for i in range(i_lo, i_hi):
            if not active[i]:
                continue
            k = K[i]
            t = k * Tc
            t1 = (k + 1) * Tc  # the next sample's time, as the rollout computes it
            for j in range(ns):
                sn[j] = S[i, j]
            u[0] = U[i, 0]
            u[1] = U[i, 1]
            hold(t, sn, u, HP[i])
            U[i, 0] = u[0]  # the command as applied (after the robot's hold)
            U[i, 1] = u[1]
            for j in range(ns):  # the held state is the run's state (the rollout commits it)
                S[i, j] = sn[j]
            code = 0
            if has_check:  # the rollout's robot check: after the hold, on the held state
                if has_out:
                    outputs(PP[i], HP[i], sn, u, tmp, out)
                code = check(t, sn, u, HP[i], out)
            if code != 0:  # ended at this sample (t_end = t): not advanced, k stays
                o_status[i] = R_ROBOT + code
                for j in range(ns):
                    o_end[i, j] = sn[j]
                continue
            status = advance(t, sn, u, PP[i], HP[i], n_sub, h, Tc, beta_min, Kw, tmp)
            o_status[i] = status
            K[i] = k + 1
            for j in range(ns):
                o_end[i, j] = sn[j]
            if status == R_DURATION:
                for j in range(ns):
                    S[i, j] = sn[j]
                observe(t1, k + 1, S[i], HP[i], SEED[i], EM[i], SH[i])
            elif status == R_FELL:
                observe(t1, k + 1, o_end[i], HP[i], SEED[i], EM[i], SH[i])
        W[0] = 0.0  # used after the views: keeps W alive while they are

    @njit(nogil=True, error_model="numpy")
    def observe_range(i_lo, i_hi, S, HP, SEED, EM, SH, mask, K, Tc):
        for i in range(i_lo, i_hi):
            if mask[i]:
                observe(K[i] * Tc, K[i], S[i], HP[i], SEED[i], EM[i], SH[i])

    return step_range, observe_range


class BatchStep:
    """N runs of one robot, stepped one control period at a time by external actions.

    Parameters
    ----------
    robot : Robot or {"torque", "velocity"}
        The robot (a kind names the ideal robot of :func:`gyrover.robot.ideal_robot`).
    plant_params : array, (5,) or (N, 5)
        True physical parameters (m, R, Ix, Iz, g), per run or shared.
    n : int
        Number of runs (environments).
    hw_params : array, optional
        Hardware parameters (default ``robot.hp``), (n_hp,) or (N, n_hp).
    seeds : array of uint64, optional
        Per-run seeds of the sensor noise (default ``seed_for(0, i)``); a reset can
        replace them.
    control_period, max_step, beta_min : float
        As for :func:`gyrover.engine.simulate_batch`.
    engine : {"numba", "numpy"}
    lanes : bool, optional
        Step blocks of :data:`gyrover.engine.lanes.LANES` runs in SIMD lanes
        (:func:`gyrover.engine.lanes.lane_step_engine`; same bits as the per-run step).
        Default: when the robot declares ``lanes`` (the ideal torque robot) and
        ``engine="numba"``.
    threads : int, optional
        Threads stepping disjoint ranges of runs (default ``numba.get_num_threads()``;
        at most one per :data:`MIN_RUNS_PER_THREAD` runs). The result does not depend
        on it: every run is computed by the same code on its own.

    Attributes
    ----------
    state : (N, n_state)
        Each run's current state (an ended run: its last valid state).
    end_state : (N, n_state)
        The state at the end of each run's last control period (ended runs: the state
        that ended it).
    obs : (N, 8)
        The robot's observations at each run's current sample.
    em : (N, n_em)
        Estimator memory (raw sensor readings live here, :mod:`gyrover.hardware.layout`).
    k : (N,) int64
        Each run's sample index (time ``k * control_period``).
    status : (N,) int64
        0 running, 1 fell, 2 non_finite, ``R_ROBOT + k`` the robot's ``k``-th end reason.
    reasons : tuple of str
        The name of every status code (:func:`gyrover.engine.spec.reasons_of`).
    applied : (N, 2)
        Each run's command of its last step as the robot's hold applied it (0 after a
        reset).
    """

    def __init__(self, robot: Robot | str, *, plant_params: np.ndarray, n: int,
                 hw_params: np.ndarray | None = None, seeds: np.ndarray | None = None,
                 control_period: float = 1e-3, max_step: float = 1e-3,
                 beta_min: float = DEFAULT_BETA_MIN, engine: str = "numba",
                 threads: int | None = None, lanes: bool | None = None) -> None:
        if engine not in ("numba", "numpy"):
            raise ValueError(f"unknown engine {engine!r} (numpy or numba)")
        if not (np.isfinite(control_period) and control_period > 0):
            raise ValueError("control_period must be > 0")
        if not (np.isfinite(max_step) and max_step > 0):
            raise ValueError("max_step must be > 0")
        if not np.isfinite(beta_min):
            raise ValueError("beta_min must be finite")
        if isinstance(n, bool) or int(n) < 1:
            raise ValueError(f"n must be >= 1, got {n!r}")
        if threads is not None and (isinstance(threads, bool) or int(threads) < 1):
            raise ValueError(f"threads must be >= 1, got {threads!r}")
        self.robot = ideal_robot(robot) if isinstance(robot, str) else robot
        #: end reasons by status code: the engine's, then the robot's own
        self.reasons = reasons_of(self.robot)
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
        self.end_state = np.zeros_like(self.state)
        self.em = np.zeros((self.n, self.robot.n_em))
        self.obs = np.zeros((self.n, 8))
        self.status = np.zeros(self.n, dtype=np.int64)
        self.k = np.zeros(self.n, dtype=np.int64)
        self.applied = np.zeros((self.n, 2))
        self._fn = _compiled_step(self.robot) if engine == "numba" else None
        if engine == "numpy":
            self._plant = bind_plant(self.robot.deriv, self.robot.on_sample,
                                     self.robot.disturb)
        can_lanes = engine == "numba" and self.robot.lane_block == "ideal_torque" \
            and self.robot.n_state == 8 and not self.robot.end_reasons
        if lanes and not can_lanes:
            raise ValueError("the lane step covers the numba engine on a robot declaring "
                             "its lane block (lane_block='ideal_torque': the ideal torque "
                             "robot)")
        self.lanes = bool(can_lanes if lanes is None else lanes)
        if threads is None:
            import numba

            threads = numba.get_num_threads()
        nt = max(1, min(int(threads), self.n // MIN_RUNS_PER_THREAD))
        self._ranges = _split(self.n, nt)
        if self.lanes:
            eng = lane_step_engine()
            big = self.n >= eng.lanes
            self._lane_fn = eng.fn if big else eng.small
            self._blocks = _split(-(-self.n // eng.lanes) if big else self.n, nt)
        self._pool = ThreadPoolExecutor(nt) if nt > 1 and engine == "numba" else None

    @property
    def t(self) -> np.ndarray:
        """Time of each run's current sample [s], (N,)."""
        return self.k * self.control_period

    @property
    def end_reason(self) -> np.ndarray:
        """Why each run ended, (N,) str: ``""`` while it runs, else a name of
        :attr:`reasons` (``"fell"``, ``"non_finite"`` or one of the robot's
        :attr:`~gyrover.robot.Robot.end_reasons`)."""
        names = np.asarray(("",) + self.reasons[1:])
        return names[self.status]

    @property
    def threads(self) -> int:
        """Threads a step runs on."""
        return len(self._blocks if self.lanes else self._ranges) if self._pool else 1

    def _run(self, fn, *args, ranges: list[tuple[int, int]] | None = None) -> None:
        ranges = self._ranges if ranges is None else ranges
        _call(fn, 0, 0, *args)  # compile (or load from the cache) only
        if self._pool is None or len(ranges) == 1:
            fn(ranges[0][0], ranges[-1][1], *args)
            return
        for f in [self._pool.submit(fn, a, b, *args) for a, b in ranges]:
            f.result()

    def reset(self, s0: np.ndarray, mask: np.ndarray | None = None,
              seeds: np.ndarray | None = None) -> np.ndarray:
        """Start the runs in ``mask`` (default all) from ``s0`` at ``k = 0``.

        ``s0`` is (N, 8) or (N, n_state) (the rows of the other runs are ignored);
        estimator memory is cleared, status set to 0, and ``seeds`` ((N,) uint64, rows of
        the other runs ignored), when given, replace those runs' seeds. Returns the
        observations (N, 8).
        """
        s0 = np.atleast_2d(np.asarray(s0, dtype=float))
        if s0.shape[1] == 8 and self.robot.n_state != 8:
            s0 = self.robot.initial_state(s0)
        if s0.shape != self.state.shape:
            raise ValueError(f"s0 must have shape ({self.n}, 8) or {self.state.shape}, "
                             f"got {s0.shape}")
        m = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if m.shape != (self.n,):
            raise ValueError(f"mask must have shape ({self.n},), got {m.shape}")
        if not np.all(np.isfinite(s0[m])):
            raise ValueError("s0 must be finite")
        if seeds is not None:
            sd = np.asarray(seeds)
            if sd.shape != (self.n,) or not np.issubdtype(sd.dtype, np.integer):
                raise ValueError(f"seeds must be ({self.n},) integers, got {sd.shape} "
                                 f"{sd.dtype}")
            self.seed[m] = sd[m].astype(np.uint64)
        self.state[m] = s0[m]
        self.end_state[m] = s0[m]
        self.em[m] = 0.0
        self.obs[m] = 0.0
        self.status[m] = R_DURATION
        self.k[m] = 0
        self.applied[m] = 0.0
        self._observe(np.ascontiguousarray(m))
        return self.obs.copy()

    def _observe(self, m: np.ndarray) -> None:
        if self._fn is not None:
            with np.errstate(all="ignore"):
                self._run(self._fn[1], self.state, self.hp, self.seed, self.em, self.obs, m,
                          self.k, self.control_period)
            return
        self._observe_numpy(m)

    def _observe_numpy(self, m: np.ndarray, fell: np.ndarray | None = None) -> None:
        # as observe_range and step_range: a run is observed in its state, one that fell
        # in its end state, and what observe writes into the state (the full robot's
        # estimate registers) stays there
        f_all = np.zeros(self.n, dtype=bool) if fell is None else fell
        for k in np.unique(self.k[m]):  # the kernels take one sample time per call
            i = np.flatnonzero(m & (self.k == k))
            f = f_all[i]
            states = np.where(f[:, None], self.end_state[i], self.state[i])
            S, HP, EM, SH = (np.ascontiguousarray(a.T)
                             for a in (states, self.hp[i], self.em[i], self.obs[i]))
            with np.errstate(all="ignore"):
                self.robot.observe(k * self.control_period, int(k), S, HP, self.seed[i], EM,
                                   SH)
            self.em[i], self.obs[i] = EM.T, SH.T
            self.state[i[~f]] = S.T[~f]
            self.end_state[i[f]] = S.T[f]

    def step(self, actions: np.ndarray, mask: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every running run (of ``mask``, default all) one control period under
        ``actions`` (N, 2), held.

        Runs outside ``mask`` (e.g. those a vector env has just reset) and ended runs
        are left as they are. Returns ``(state, obs, status)``: full states (N, n_state),
        observations at the new sample (N, 8), and end codes (N,) (0 running, 1 fell,
        2 non_finite, ``R_ROBOT + k`` the robot's ``k``-th end reason: :attr:`end_reason`).
        ``actions`` is not modified; :attr:`applied` holds the commands as the robot's
        hold applied them (torque limits, friction compensation).
        """
        a = np.asarray(actions, dtype=float)
        if a.shape not in ((self.n, 2), (2,)):
            raise ValueError(f"actions must have shape ({self.n}, 2), got {a.shape}")
        u = np.array(np.broadcast_to(a, (self.n, 2)))
        active = self.status == R_DURATION
        if mask is not None:
            m = np.asarray(mask, dtype=bool)
            if m.shape != (self.n,):
                raise ValueError(f"mask must have shape ({self.n},), got {m.shape}")
            active &= m
        status = np.zeros(self.n, dtype=np.int64)
        if self.lanes:
            with np.errstate(all="ignore"):
                self._run(self._lane_fn, self.state, u, self.pp, active, self.k, self.n_sub,
                          self.h, self.beta_min, status, self.end_state, self.obs,
                          ranges=self._blocks)
        elif self._fn is not None:
            with np.errstate(all="ignore"):
                self._run(self._fn[0], self.state, u, self.pp, self.hp, self.seed, self.em,
                          self.obs, active, self.k, self.n_sub, self.h, self.control_period,
                          self.beta_min, status, self.end_state)
        else:
            self._step_numpy(u, active, status)
        self.status = np.where(active, status, self.status)
        self.applied[active] = u[active]
        return self.state.copy(), self.obs.copy(), self.status.copy()

    def _step_numpy(self, u: np.ndarray, active: np.ndarray, status: np.ndarray) -> None:
        k0 = self.k.copy()
        for k in np.unique(k0[active]):  # the kernels take one sample time per call
            i = np.flatnonzero(active & (k0 == k))
            t = k * self.control_period
            sn = np.ascontiguousarray(self.state[i].T)
            U = np.ascontiguousarray(u[i].T)
            PP = np.ascontiguousarray(self.pp[i].T)
            HP = np.ascontiguousarray(self.hp[i].T)
            K = np.zeros((self._plant.stages,) + sn.shape)
            tmp = np.zeros_like(sn)
            with np.errstate(all="ignore"):
                self._plant.hold(t, sn, U, HP)
                u[i] = U.T
                self.state[i] = sn.T  # the held state is the run's state (as in the rollout)
                code = np.zeros(i.shape, dtype=np.int64)
                if self.robot.end_reasons:  # the rollout's robot check, on the held state
                    out = np.zeros((max(len(self.robot.output_names), 1), i.size))
                    if self.robot.output_names:
                        self.robot.outputs(PP, HP, sn, U, tmp, out)
                    code = np.broadcast_to(self.robot.check(t, sn, U, HP, out), i.shape)
                st = self._plant.advance(t, sn, U, PP, HP, self.n_sub, self.h,
                                         self.control_period, self.beta_min, K, tmp)
            st = np.broadcast_to(st, i.shape)
            hit = code != 0  # ended at this sample: not advanced, k stays
            status[i] = np.where(hit, R_ROBOT + code, st)
            self.end_state[i[hit]] = self.state[i[hit]]
            go, st = i[~hit], st[~hit]
            self.end_state[go] = sn.T[~hit]
            ok = go[st == R_DURATION]
            self.state[ok] = self.end_state[ok]
            self.k[go] = k + 1
            m = np.zeros(self.n, dtype=bool)
            m[go[st != R_NON_FINITE]] = True  # running or fell: observed (not non_finite)
            fell = np.zeros(self.n, dtype=bool)
            fell[go[st == R_FELL]] = True
            self._observe_numpy(m, fell)

    def close(self) -> None:
        """Stop the step's threads (later steps run on the calling thread)."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
