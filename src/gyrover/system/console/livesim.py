"""A stand-in live robot for the console: the simulator stepped in real time in one thread.

The on-board system of issue 12 (sensor server, controller, communication server in
separate processes) is where the console belongs; this backend lets the console run,
and be tested, on its own: it implements the console's backend interface
(:class:`~gyrover.system.console.backend.ConsoleBackend`) with the project's own laws
and plant kernels, stepped by the offline engine's own stages for one run
(:mod:`gyrover.engine.stages`: observe, control, hold, advance, in the rollout's order),
on the ideal robot:

* balance: ``balance/improved`` (torque plant, eq. 1);
* goto, line, route: ``position/improved``, ``line/improved``, ``route/improved``
  (velocity plant, eq. 18);
* manual: the sticks ask for a speed ``speed * SPEED_MAX`` and a turning rate
  ``turn * TURN_RATE_MAX``; a goal is carried ``lookahead_m`` ahead of the robot in
  the direction ``alpha + turning rate * 1 s``, which the improved position law follows
  at the requested speed (``v_cruise``). Letting go (all axes 0) or no drive message
  for ``deadman_s`` falls back to balance;
* safe-stop: wheel and steering rates ramp to zero, the robot lays itself onto its side
  (an ending, not a fall); e-stop: motors off at once.

The loop runs at ``control_period`` (20 ms by default: the numpy reference loop costs
about 1.3 ms per period here; issue 12's controller runs at 1 ms) against absolute
monotonic deadlines; every sample is published as telemetry and written to the flight
log in the on-board system's format (its recorder's writer and schema,
:mod:`gyrover.system.messages`): the true state on ``/sim/truth``, every operator
command as the supervising command it stands for on ``/supervisor/command``
(``joystick``, ``mode``, ``params_set``), refusals on ``/supervisor/reply``, events on
``/event``, the mode at 10 Hz on ``/status``; so ``gyrover log export`` reads it.
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ValidationError

from ..._hints import did_you_mean
from ...control import get_controller
from ...engine import DEFAULT_BETA_MIN, ideal_robot
from ...engine.spec import R_DURATION
from ...engine.stages import ControlStages, PlantStages
from ...model import STATE_NAMES
from ...params import Params
from ...tasks import get_task
from ...tasks.base import GOAL_TOLERANCE
from .. import messages as M
from ..recorder import FLUSH_S
from ..recorder import _Log as SystemLog  # the on-board recorder's writer: one log format
from .commands import (
    CommandError,
    Drive,
    EStop,
    Goto,
    Heartbeat,
    Line,
    Preset,
    Reset,
    Route,
    SafeStop,
    SetMode,
    SetParams,
)

__all__ = ["LiveSim", "PRESETS", "SPEED_MAX", "TURN_RATE_MAX"]

#: Full-stick speed [m/s] and turning rate [rad/s] (the on-board manual law's defaults).
SPEED_MAX, TURN_RATE_MAX = 1.5, 1.0

#: The paper's three experiments (Sec. 7.1-7.3): start state and command.
PRESETS: dict[str, dict] = {
    "balance": {"start": {}, "command": {"type": "mode", "mode": "balance"}},
    "position": {"start": {"x0": 3.0, "y0": 4.0, "beta0": math.pi / 2, "alpha_dot0": 0.0,
                           "gamma_dot0": 0.0},
                 "command": {"type": "goto", "x": 0.0, "y": 0.0}},
    "line": {"start": {"x0": 0.0, "y0": -0.3, "beta0": math.pi / 2, "alpha_dot0": 0.0,
                       "gamma_dot0": 0.0},
             "command": {"type": "line", "x1": 0.0, "y1": 0.0, "x2": 5.0, "y2": 0.0}},
}

#: the loop's least wait between two steps [s], even when it is behind
YIELD_S = 1e-4
_TASK_OF = {"balance": "balance", "manual": "position", "goto": "position", "line": "line",
            "route": "route"}


class LiveSim:
    """The simulated robot in real time, behind the console's backend interface.

    Parameters
    ----------
    run_dir : Path
        Directory of this run (created): the flight log ``log.mcap`` goes there.
    control_period : float
        Control sample period [s]; also the telemetry period.
    max_step : float
        Largest RK4 step [s] within a period.
    time_scale : float
        Simulated seconds per real second (1: real time).
    v_max : float
        Manual drive speed at full stick [m/s].
    turn_rate_max : float
        Manual turning rate at full stick [rad/s].
    deadman_s : float
        Manual mode falls back to balance after this long without a drive message [s].
    engine : {"numpy", "numba"}
        How the engine's stages run (the same bits; numba compiles them at start-up).
    """

    def __init__(self, run_dir: Path, *, control_period: float = 0.02, max_step: float = 0.005,
                 time_scale: float = 1.0, v_max: float = SPEED_MAX,
                 turn_rate_max: float = TURN_RATE_MAX, lookahead_m: float = 1.0,
                 deadman_s: float = 0.5, beta_min: float = DEFAULT_BETA_MIN,
                 engine: str = "numpy"):
        if not (control_period > 0 and max_step > 0 and time_scale > 0 and v_max > 0
                and deadman_s > 0):
            raise ValueError("control_period, max_step, time_scale, v_max, deadman_s must be > 0")
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.params = Params()
        self._pp = self.params.as_array().astype(float)
        self.Tc, self.time_scale = float(control_period), float(time_scale)
        self.n_sub = max(1, math.ceil(control_period / max_step - 1e-9))
        self.v_max, self.lookahead, self.deadman = float(v_max), float(lookahead_m), deadman_s
        self.w_max = float(turn_rate_max)
        self.beta_min = beta_min
        self._ctrl = {m: get_controller(t, "improved") for m, t in _TASK_OF.items()}
        self._control = {m: ControlStages(c, engine) for m, c in self._ctrl.items()}
        self._plant = {kind: PlantStages(ideal_robot(kind), control_period=self.Tc,
                                         max_step=max_step, beta_min=beta_min, engine=engine)
                       for kind in ("torque", "velocity")}
        self._gains: dict[str, BaseModel] = {t: self._ctrl[m].gains()
                                             for m, t in _TASK_OF.items()}
        self.log = SystemLog(str(self.run_dir / "log.mcap"), self.params.R)
        self._last_flush = time.monotonic()
        self._msg_seq = 0
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._latest: dict | None = None
        self.stats = {"overruns": 0, "rejected": 0, "deadman": 0, "steps": 0}
        self._reset({})

    # ----------------------------------------------------------------- state machine
    def _reset(self, start: dict) -> None:
        st = dict(get_task("balance").start)
        st.update(start)
        if st.get("gamma_dot0") is None:
            from ...control.balance import steady_turn_gamma_dot

            st["gamma_dot0"] = steady_turn_gamma_dot(self.params, st["beta0"], st["alpha_dot0"])
        self.t = 0.0
        self._k = 0  # samples since the reset: t = k Tc, as the engine's rollout
        self.seq = 0
        self._s = np.array([st[f"{n}0"] for n in STATE_NAMES], dtype=float)
        self._u = np.zeros(2)
        self.ended: str | None = None  # "fell", "safe_stop", "estop"
        self.goal: tuple[float, float] | None = None
        self.line: tuple[float, float, float, float] | None = None
        self.waypoints: list[tuple[float, float]] | None = None
        self.drive = (0.0, 0.0)
        self._drive_mono = 0.0
        self._carrot: tuple[float, float] | None = None
        self._safe_t0 = 0.0
        self._set_mode("balance")

    def _set_mode(self, mode: str, ref: np.ndarray | None = None) -> None:
        self.mode = mode
        if mode in _TASK_OF:
            c = self._ctrl[mode]
            self._c = c
            self._robot = ideal_robot(c.plant)
            self._g = c.gain_vector(self._gains[c.task]).astype(float)
            self._ref = np.zeros(1) if ref is None else np.array(ref, dtype=float).reshape(-1)
            self._cs = np.zeros(c.n_memory)
            self._first = True  # the law's memory starts at its first sample (init)
        else:
            self._c = None
            self._robot = ideal_robot("velocity" if mode == "safe_stop" else "torque")
        self._em = np.zeros(self._robot.n_em)
        self._sh = np.zeros(8)
        self._event("mode", to=mode)

    def _record(self, topic: str, msg) -> None:
        self._msg_seq += 1
        msg.seq, msg.mono_ns, msg.t = self._msg_seq, time.monotonic_ns(), self.t
        self.log.add(topic, msg)

    def _event(self, kind: str, **detail) -> None:
        self._record("event", M.Event(source="console-sim", kind=kind,
                                      detail={"mode": self.mode, **detail}))

    # ------------------------------------------------------------------- the backend
    def submit(self, cmd: BaseModel, client: str = "console") -> dict:  # one process, one clock
        """Apply one validated command; raises :class:`CommandError` (nothing changes)."""
        with self._lock:
            sup = None if isinstance(cmd, Drive | Heartbeat) else self._supervisor(cmd)
            if sup is not None:
                self._record("supervisor/command", sup)
            try:
                return self._apply(cmd)
            except CommandError as e:
                self.stats["rejected"] += 1
                self._record("supervisor/reply", M.Reply(id=sup.id if sup else "", ok=False,
                                                         error=str(e)))
                raise

    def _supervisor(self, cmd: BaseModel):
        """The supervising command (messages.py) a console command stands for, to the log."""
        cid = f"console-{self._msg_seq + 1}"
        if isinstance(cmd, SetParams):
            return M.ParamsSet(id=cid, values=dict(cmd.values))
        mode, extra = {
            SetMode: ("balance", {}), SafeStop: ("safe_stop", {}), EStop: ("idle", {}),
        }.get(type(cmd), (None, {}))
        if isinstance(cmd, Goto):
            mode, extra = "position", {"goal": [cmd.x, cmd.y]}
        elif isinstance(cmd, Line):
            mode, extra = "line", {"line": [cmd.x1, cmd.y1, cmd.x2, cmd.y2]}
        elif isinstance(cmd, Route):
            mode, extra = "route", {"waypoints": [list(p) for p in cmd.waypoints]}
        if mode is None:  # reset, preset: stand-in commands, logged as events
            self._event("console_command", command=cmd.model_dump())
            return None
        return M.Mode(id=cid, mode=mode, **extra)

    def _apply(self, cmd: BaseModel) -> dict:
        if isinstance(cmd, Heartbeat):
            return {"server_ns": time.monotonic_ns()}
        if isinstance(cmd, Reset):
            self._reset({})
            return {"mode": self.mode}
        if isinstance(cmd, Preset):
            p = PRESETS[cmd.name]
            self._reset(p["start"])
            from .commands import parse_command

            return self._apply(parse_command(p["command"]))
        if isinstance(cmd, EStop):
            if self.mode != "estop":
                self._set_mode("estop")
            return {"mode": self.mode}
        if self.ended is not None or self.mode == "estop":
            raise CommandError(f"the run has ended ({self.ended or 'estop'}): reset first")
        if isinstance(cmd, SetParams):
            return self._set_params(cmd.values)
        if isinstance(cmd, SafeStop):
            self._safe_t0 = self.t
            self._safe_from = (float(self._s[5]), float(self._s[7]))
            self._set_mode("safe_stop")
        elif isinstance(cmd, SetMode):
            self._set_mode("balance")
        elif isinstance(cmd, Goto):
            self.goal, self.line, self.waypoints = (cmd.x, cmd.y), None, None
            self._set_mode("goto", np.array([cmd.x, cmd.y]))
        elif isinstance(cmd, Line):
            if (cmd.x1, cmd.y1) == (cmd.x2, cmd.y2):
                raise CommandError("line: P1 and P2 must differ")
            self.goal, self.line, self.waypoints = None, (cmd.x1, cmd.y1, cmd.x2, cmd.y2), None
            self._set_mode("line", np.array([cmd.x1, cmd.y1, cmd.x2, cmd.y2]))
        elif isinstance(cmd, Route):
            from ...control.route import route_ref

            try:
                ref = route_ref(np.array(cmd.waypoints, dtype=float))
            except ValueError as e:
                raise CommandError(f"route: {e}") from None
            self.goal, self.line, self.waypoints = None, None, list(cmd.waypoints)
            self._set_mode("route", ref)
        elif isinstance(cmd, Drive):
            self._drive(cmd)
        return {"mode": self.mode}

    def _drive(self, cmd: Drive) -> None:
        now = time.monotonic()
        self.drive = (cmd.speed, cmd.turn)
        self._drive_mono = now
        v, w = cmd.speed * self.v_max, cmd.turn * self.w_max
        let_go = cmd.speed == 0.0 and cmd.turn == 0.0
        self._record("supervisor/command", M.Joystick(speed=v, turn_rate=w, deadman=not let_go))
        if let_go:
            if self.mode == "manual":  # let go: dead-man
                self._set_mode("balance")
            return
        if self.mode != "manual":
            self.goal = self.line = self.waypoints = None
        x, y, a = (float(self._s[i]) for i in range(3))
        heading = a + w * 1.0 + (math.pi if v < 0 else 0.0)
        gx, gy = x + self.lookahead * math.cos(heading), y + self.lookahead * math.sin(heading)
        g = self._gains["position"].model_copy(update={"v_cruise": max(abs(v), 0.05)})
        self._carrot = (gx, gy)
        if self.mode != "manual":
            self._set_mode("manual", np.array([gx, gy]))
        self._g = self._ctrl["manual"].gain_vector(g).astype(float)
        self._ref = np.array([gx, gy])

    def _set_params(self, values: dict[str, float]) -> dict:
        """All or nothing: every key must be a gain of one of the laws, every value valid."""
        new = dict(self._gains)
        left = dict(values)
        for task, gains in self._gains.items():
            mine = {k: v for k, v in left.items() if k in type(gains).model_fields}
            if mine:
                try:
                    new[task] = type(gains)(**{**gains.model_dump(), **mine})
                except ValidationError as e:
                    err = e.errors()[0]
                    loc = ".".join(str(p) for p in err.get("loc", ())) or ",".join(mine)
                    raise CommandError(f"{task} gains: {loc}: {err['msg']}") from None
        unknown = sorted(k for k in left
                         if not any(k in type(g).model_fields for g in self._gains.values()))
        if unknown:
            every = [k for g in self._gains.values() for k in type(g).model_fields]
            raise CommandError(f"unknown parameter {unknown[0]!r}"
                               f"{did_you_mean(unknown[0], every)}")
        self._gains = new
        if self._c is not None and self.mode != "manual":
            self._g = self._c.gain_vector(self._gains[self._c.task]).astype(float)
        self._event("params_set", values=dict(values))
        return {"params": self.describe_params()}

    def describe_params(self) -> dict:
        """Every run-time gain: {task: {name: {value, description}}}."""
        out: dict = {}
        for task, g in self._gains.items():
            fields = type(g).model_fields
            out[task] = {k: {"value": float(v), "description": fields[k].description or ""}
                         for k, v in g.model_dump().items()}
        return out

    def latest(self) -> dict | None:
        """The newest telemetry sample (JSON-safe), or None before the first."""
        return self._latest

    # ---------------------------------------------------------------------- the loop
    def _step(self) -> None:
        if self.ended is None and self.mode == "manual" and \
                time.monotonic() - self._drive_mono > self.deadman:
            self.stats["deadman"] += 1
            self._set_mode("balance")
        s, u, c = self._s, self._u, self._c
        plant = self._plant[self._robot.kind]
        hp = self._robot.hp
        if self.ended is None and self.mode == "estop":
            u[:] = 0.0
        elif self.mode == "safe_stop":
            # rates ramp to zero over 3 s; the velocity plant holds them exactly (eq. 18)
            f = max(0.0, 1.0 - (self.t - self._safe_t0) / 3.0)
            u[0], u[1] = f * self._safe_from[0], f * self._safe_from[1]
        elif c is not None and self.ended is None:  # the engine's controller step
            plant.observe(self.t, self._k, s, hp, np.uint64(0), self._em, self._sh)
            self._control[self.mode].control(self.t, self._first, self._sh, self._pp,
                                             self._g, self._ref, self._cs, u)
            self._first = False
        if self.ended is None:
            plant.hold(self.t, s, u, hp)
        self._publish()
        if self.ended is not None:
            self._tick()
            return
        sn = s.copy()
        status = plant.advance(self.t, sn, u, self._pp, hp)
        self._tick()
        if status == R_DURATION:
            self._s = sn
        else:  # the last valid state is kept
            self.ended = {"safe_stop": "safe_stop", "estop": "estop"}.get(self.mode, "fell")
            self._event("ended", ended=self.ended)
        if self.mode in ("goto", "route", "line") and self._goal_reached():
            self._event("goal_reached")
            self._set_mode("balance")

    def _tick(self) -> None:
        self._k += 1
        self.t = self._k * self.Tc

    def _goal_reached(self) -> bool:
        x, y = float(self._s[0]), float(self._s[1])
        tol = self._gains["position"].model_dump().get("goal_tolerance", GOAL_TOLERANCE)
        end = (self.goal if self.mode == "goto" else
               self.line[2:] if self.mode == "line" else self.waypoints[-1])
        return math.hypot(x - end[0], y - end[1]) <= max(tol, GOAL_TOLERANCE)

    def _publish(self) -> None:
        s, u = self._s, self._u
        mono = time.monotonic_ns()
        self.seq += 1
        state = {n: float(s[i]) for i, n in enumerate(STATE_NAMES)}
        self._record("sim/truth", M.Truth(k=self.seq, **state, u1=float(u[0]), u2=float(u[1]),
                                          kind=self._robot.kind, fallen=self.ended == "fell"))
        if self.seq % 5 == 0:  # 10 Hz at the default period
            task = _TASK_OF.get(self.mode, "")
            self._record("status", M.Status(
                mode=self.mode, task=task, controller="improved" if task else "", k=self.seq,
                counters=dict(self.stats), goal=list(self.goal) if self.goal else None,
                line=list(self.line) if self.line else None,
                waypoints=[list(p) for p in self.waypoints] if self.waypoints else None))
        if time.monotonic() - self._last_flush >= FLUSH_S:  # crash-safe: a chunk per 100 ms
            self.log.flush()
            self._last_flush = time.monotonic()
        self._latest = {
            "t": self.t, **state, "u1": float(u[0]), "u2": float(u[1]), "mono_ns": mono,
            "seq": self.seq, "mode": self.mode, "plant": self._robot.kind, "ended": self.ended,
            "goal": self.goal, "line": self.line, "waypoints": self.waypoints,
            "carrot": self._carrot if self.mode == "manual" else None,
            "drive": list(self.drive), "camera": None, "stats": dict(self.stats)}
        self.stats["steps"] += 1

    def _run(self) -> None:
        period_ns = int(self.Tc / self.time_scale * 1e9)
        nxt = time.monotonic_ns()
        while not self._stop.is_set():
            with self._lock:
                self._step()
            nxt += period_ns
            now = time.monotonic_ns()
            if now > nxt + 5 * period_ns:  # a stall: count it, restart the deadlines
                self.stats["overruns"] += 1
                nxt = now
            # a wait even when behind: the web handlers need the lock between steps, and a
            # lock is not fair (re-taken at once, it starved them: fewer drive commands)
            self._stop.wait(max(YIELD_S, (nxt - now) / 1e9))

    def start(self) -> None:
        """Start the real-time loop (a daemon thread)."""
        self._thread = threading.Thread(target=self._run, name="gyrover-livesim", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop the loop and close the log."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        with self._lock:
            self._event("shutdown")
            self.log.close()
