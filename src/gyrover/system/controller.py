"""The controller program: the registered laws on the live sensor stream, and the modes.

:class:`LawRunner` runs a law through the offline engine's controller step
(:func:`gyrover.engine.loop.bind_control`: ``init`` at its first sample, then ``law`` every
sample), so a lockstep run reproduces the offline run bit for bit, with either engine.
:class:`ModeMachine` holds the mode (idle, manual, balance, position, line, route,
safe-stop), validates supervising commands, applies them at the next period boundary and
answers them. ``python -m gyrover.system.controller CONFIG`` runs the program.
"""

from __future__ import annotations

import json
import math
import os
import queue
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np

from ..control import get_controller
from ..control.base import Controller
from ..engine.stages import ControlStages
from . import messages as M
from .config import MODE_TASK, RunConfig
from .files import write_atomic
from .laws import MANUAL, SAFE_STOP
from .params_service import ParamsError, ParamStore

__all__ = ["LawRunner", "ModeMachine", "CommandError", "main"]

TRACKING = ("position", "line", "route")


class CommandError(ValueError):
    """A supervising command that is rejected (one line, sent back in the Reply)."""


class LawRunner:
    """One law on the live stream through the engine's controller step
    (:class:`gyrover.engine.stages.ControlStages`): its memory, gains and reference."""

    def __init__(self, controller: Controller, pc: np.ndarray, gains: np.ndarray,
                 ref: np.ndarray, engine: str = "numpy") -> None:
        self.c = controller
        self.stages = ControlStages(controller, engine)
        self.pc = np.array(pc, dtype=float).reshape(-1)
        self.g = np.array(gains, dtype=float).reshape(-1)
        self.ref = np.array(ref, dtype=float).reshape(-1)
        self.cs = np.zeros(controller.n_memory)
        self.u = np.zeros(2)
        self.started = False

    def step(self, t: float, sh: np.ndarray) -> np.ndarray:
        """The law's output (2,) for the estimate ``sh`` (8,) at time t; at the first
        sample (or a takeover) the law's memory starts from the live estimate."""
        s = np.array(sh, dtype=float).reshape(8)
        cs_new, u_new = self.cs.copy(), self.u.copy()
        self.stages.control(t, not self.started, s, self.pc, self.g, self.ref, cs_new, u_new)
        self.started = True
        self.cs, self.u = cs_new, u_new
        return u_new.copy()

    def warm_up(self, sh: np.ndarray) -> None:
        """Compile (or load) the law before the run, on copies: nothing changes."""
        keep = (self.cs.copy(), self.u.copy(), self.started)
        self.started = False
        self.step(0.0, sh)
        self.cs, self.u, self.started = keep

    def set_gains(self, gains: np.ndarray) -> None:
        self.g = np.array(gains, dtype=float).reshape(-1)

    def set_ref(self, ref: np.ndarray) -> None:
        self.ref = np.array(ref, dtype=float).reshape(-1)


def _finite(name: str, xs) -> list[float]:
    out = [float(x) for x in xs]
    if not all(math.isfinite(x) for x in out):
        raise CommandError(f"{name}: coordinates must be finite")
    if any(abs(x) > 1e4 for x in out):
        raise CommandError(f"{name}: coordinates beyond 10 km")
    return out


class ModeMachine:
    """Modes and their laws; every change is applied at a period boundary.

    Parameters
    ----------
    cfg : RunConfig
    scenario : gyrover.scenario.Scenario
        The starting scenario (its laws' gains, the controller's model parameters).
    """

    def __init__(self, cfg: RunConfig, scenario) -> None:
        self.cfg = cfg
        self.pc = scenario.params.as_array()
        self.params = ParamStore()
        self.mode = "idle"
        self.key = ""
        self.runner: LawRunner | None = None
        self.kind = "off"
        self.ref_info: dict = {}
        self.mode_cmd = M.Mode(mode="idle")
        self.pending: list = []
        self.counters = {"rejected": 0, "accepted": 0, "frames": 0, "frame_gaps": 0,
                         "link_lost": 0, "dropped": 0}
        self.last_link_ns = M.now_ns()
        self.joystick = (0.0, 0.0)
        self.events: list[tuple[str, dict]] = []
        self.down = False
        self.estop = False  # the sensor server's e-stop is latched (from the frames)
        c = scenario.controller
        self.params.gains(f"{c.task}/{c.name}", c.gains, scenario.gains)
        mode = cfg.mode
        start = {"mode": mode, "controller": cfg.controller}
        if mode == "position":
            start["goal"] = list(scenario.ref[:2])
        elif mode == "line":
            start["line"] = list(scenario.ref[:4])
        elif mode == "route":
            from ..control.route import waypoints_of

            start["waypoints"] = [list(p) for p in waypoints_of(scenario.ref)]
        self._switch(M.Mode(**start), t=0.0)
        if self.runner is not None:
            self.runner.warm_up(scenario.s0[:8])
        for law in (MANUAL, SAFE_STOP):  # the laws a mode change may need at once
            LawRunner(law, self.pc, law.gain_vector(), np.zeros(2), cfg.engine
                      ).warm_up(scenario.s0[:8])

    # ----------------------------------------------------------------- validation
    def _law_for(self, mode: str, name: str | None) -> Controller:
        if mode == "manual" or mode == "balance" and self.cfg.circle:
            return MANUAL
        if mode == "safe_stop":
            return SAFE_STOP
        try:
            return get_controller(MODE_TASK[mode], name or "improved")
        except (KeyError, ValueError) as e:
            raise CommandError(str(e).strip("'\"")) from None

    def _ref_for(self, cmd: M.Mode, t: float) -> tuple[np.ndarray, dict]:
        mode = cmd.mode
        if mode == "position":
            if cmd.goal is None or len(cmd.goal) != 2:
                raise CommandError("position: goal [x, y] required")
            g = _finite("goal", cmd.goal)
            return np.array(g), {"goal": g}
        if mode == "line":
            if cmd.line is None or len(cmd.line) != 4:
                raise CommandError("line: line [x1, y1, x2, y2] required")
            ln = _finite("line", cmd.line)
            if ln[0] == ln[2] and ln[1] == ln[3]:
                raise CommandError("line: P1 and P2 must differ")
            return np.array(ln), {"line": ln}
        if mode == "route":
            from ..control.route import MAX_WAYPOINTS, route_ref

            w = cmd.waypoints
            if w is None or not 2 <= len(w) <= MAX_WAYPOINTS or any(len(p) != 2 for p in w):
                raise CommandError(f"route: 2 to {MAX_WAYPOINTS} waypoints [x, y] required")
            pts = np.array([_finite("waypoints", p) for p in w])
            try:
                return route_ref(pts), {"waypoints": pts.tolist()}
            except ValueError as e:
                raise CommandError(f"route: {e}") from None
        if mode == "manual":
            return np.array(self.joystick, dtype=float), {}
        if mode == "balance" and self.cfg.circle:
            # circle at the floor speed: the disk cannot stand still, so it stays in view
            g = self.params.gains("manual/joystick", MANUAL.gains)
            v = g.gd_floor * self.pc[1]
            return np.array([v, v / self.cfg.circle]), {"circle_radius": self.cfg.circle}
        if mode == "safe_stop":
            return np.array([t]), {}
        return np.zeros(1), {}

    def validate(self, cmd) -> None:
        """Raise :class:`CommandError` unless ``cmd`` can be applied."""
        if isinstance(cmd, M.Mode):
            if cmd.mode not in M.MODES:
                raise CommandError(f"unknown mode {cmd.mode!r} (choose from {', '.join(M.MODES)})")
            if self.down and cmd.mode != "idle":
                raise CommandError("the robot lies on its side: only idle")
            if self.estop and cmd.mode != "idle":
                raise CommandError("the e-stop is latched: reset it first")
            if cmd.mode not in ("idle", "manual", "safe_stop"):
                self._law_for(cmd.mode, cmd.controller)
            self._ref_for(cmd, 0.0)
        elif isinstance(cmd, M.Joystick):
            g = self.params.gains("manual/joystick", MANUAL.gains)
            for name, v, lim in (("speed", cmd.speed, g.speed_max),
                                 ("turn_rate", cmd.turn_rate, g.turn_rate_max)):
                if not math.isfinite(v) or abs(v) > lim:
                    raise CommandError(f"joystick {name} {v!r} out of range (|.| <= {lim})")
            if self.mode in ("safe_stop", "idle") or self.down:
                raise CommandError(f"no manual drive in mode {self.mode}")
        elif isinstance(cmd, M.ParamsSet):
            if not self.key:
                raise CommandError(f"no law to set parameters of (mode {self.mode})")
            try:
                self.params.validate(self.key, cmd.values)
            except ParamsError as e:
                raise CommandError(str(e)) from None

    # ------------------------------------------------------------------- commands
    def submit(self, cmd) -> M.Reply:
        """Validate now; queue for the next period boundary. The reply says which."""
        if isinstance(cmd, M.Heartbeat):
            # not the manual watchdog's food: every tab, watchers too, sends heartbeats;
            # only the driver's joystick commands keep manual mode
            return M.Reply(id=cmd.id, ok=True, data={"station_ns": cmd.station_ns,
                                                     "robot_ns": M.now_ns()})
        if isinstance(cmd, M.ParamsGet | M.ParamsDescribe):
            if not self.key:  # idle: no law runs (this raised, and the request timed out)
                return M.Reply(id=cmd.id, ok=True, data={"law": "", "values": {},
                                                         "params": {}})
            if isinstance(cmd, M.ParamsGet):
                return M.Reply(id=cmd.id, ok=True, data={"law": self.key,
                                                         "values": self.params.get(self.key)})
            return M.Reply(id=cmd.id, ok=True, data={"law": self.key,
                                                     "params": self.params.describe(self.key)})
        try:
            self.validate(cmd)
        except CommandError as e:
            self.counters["rejected"] += 1
            self.events.append(("command_rejected", {"id": cmd.id, "error": str(e)}))
            return M.Reply(id=cmd.id, ok=False, error=str(e))
        self.counters["accepted"] += 1
        if isinstance(cmd, M.Joystick):
            self.last_link_ns = M.now_ns()
        self.pending.append((cmd, self.key))  # the law it was validated for
        return M.Reply(id=cmd.id, ok=True, data={"applied": "next period"})

    def _switch(self, cmd: M.Mode, t: float) -> None:
        c = self._law_for(cmd.mode, cmd.controller) if cmd.mode != "idle" else None
        ref, info = self._ref_for(cmd, t)
        old = self.mode
        if (c is not None and self.runner is not None and cmd.mode == old
                and c is self.runner.c and np.array_equal(ref, self.runner.ref)):
            # the mode it is in, same law and reference: nothing to change (a new start
            # would reset the law's memory, e.g. the improved balance law's wheel-rate
            # floor, which a start takes as 0.3 of the present rate)
            self.events.append(("mode", {"from": old, "to": old, "law": self.key,
                                         "kept": True, **info}))
            return
        self.mode = cmd.mode
        self.ref_info = info
        self.mode_cmd = cmd
        if c is None:
            self.runner, self.kind, self.key = None, "off", ""
        else:
            self.key = f"{c.task}/{c.name}"
            gains = self.params.gains(self.key, c.gains)
            self.runner = LawRunner(c, self.pc, c.gain_vector(gains), ref, self.cfg.engine)
            self.kind = c.plant
        self.events.append(("mode", {"from": old, "to": cmd.mode, "law": self.key, **info}))

    # ------------------------------------------------------------ resume on restart
    def snapshot(self) -> dict:
        """What a restarted controller needs to go on: the mode command in force (manual
        becomes balance: a new process has no operator's sticks) and every law's gains."""
        cmd = self.mode_cmd
        mode = {"mode": "balance" if cmd.mode == "manual" else cmd.mode,
                "controller": cmd.controller, "goal": cmd.goal, "line": cmd.line,
                "waypoints": cmd.waypoints}
        return {"mode": mode, "params": self.params.all_values()}

    def restore(self, snap: dict, t: float = 0.0) -> None:
        """Take up a :meth:`snapshot` of the controller this one replaces: its gains, then
        its mode and reference (a route starts again from its first waypoint). Raises
        CommandError, ParamsError or KeyError for a snapshot it cannot take."""
        mode = M.Mode(**snap["mode"])
        self.validate(mode)
        for key, values in snap["params"].items():
            if self.params.has(key):
                self.params.commit(key, self.params.validate(key, values))
            else:  # a law this process has not built yet: its gains when it is
                self.params.preset(key, values)
        self._switch(mode, t)
        if self.runner is not None:  # the law kept by _switch gets the restored gains
            self.runner.set_gains(self.runner.c.gain_vector(self.params.gains(
                self.key, self.runner.c.gains)))
        self.events.append(("resumed", {"mode": mode.mode, "law": self.key}))

    def apply_pending(self, t: float) -> None:
        """Apply the commands accepted since the last period (at this boundary), in order.

        The queue is emptied first: a command that can no longer be applied (a joystick
        after an ``idle`` of the same period, parameters the store refuses) is dropped
        with a ``command_dropped`` event, never left to fail at every later boundary.
        Parameters go to the law they were validated for, which a mode change of the
        same period does not change."""
        pending, self.pending = self.pending, []
        for cmd, key in pending:
            try:
                self._apply(cmd, key, t)
            except (CommandError, ParamsError) as e:
                self.counters["dropped"] += 1
                self.events.append(("command_dropped", {"id": cmd.id, "error": str(e)}))

    def _apply(self, cmd, key: str, t: float) -> None:
        if isinstance(cmd, M.Mode):
            self._switch(cmd, t)
        elif isinstance(cmd, M.Joystick):
            if not cmd.deadman:
                if self.mode == "manual":
                    self._switch(M.Mode(mode="balance"), t)
                return
            if self.mode in ("safe_stop", "idle") or self.down:
                raise CommandError(f"no manual drive in mode {self.mode}")
            self.joystick = (cmd.speed, cmd.turn_rate)
            if self.mode != "manual":
                self._switch(M.Mode(mode="manual"), t)
            else:
                self.runner.set_ref(np.array(self.joystick))
        elif isinstance(cmd, M.ParamsSet):
            if not key:
                raise CommandError("no law to set parameters of (mode idle)")
            g = self.params.validate(key, cmd.values)
            self.params.commit(key, g)
            if self.runner is not None and key == self.key:
                self.runner.set_gains(self.runner.c.gain_vector(g))
            self.events.append(("params_set", {"law": key, "values": cmd.values}))

    def step(self, frame: M.SensorFrame, now_ns: int) -> tuple[str, np.ndarray]:
        """The command (kind, u) for one sensor frame, after the boundary's changes."""
        self.apply_pending(frame.t)
        self.down = frame.down
        if frame.estop and not self.estop:
            # the sensor server has latched an e-stop and lays the robot down: idle here,
            # so that after its reset nothing drives until the operator chooses a mode
            self.events.append(("estop_seen", {"mode": self.mode}))
            if self.mode != "idle":
                self._switch(M.Mode(mode="idle"), frame.t)
        self.estop = frame.estop
        if self.mode == "manual" and now_ns - self.last_link_ns > self.cfg.link_timeout * 1e9:
            self.counters["link_lost"] += 1
            self.events.append(("link_lost", {"age_s": (now_ns - self.last_link_ns) * 1e-9}))
            self._switch(M.Mode(mode="balance"), frame.t)
        if frame.down and self.mode != "idle":
            self._switch(M.Mode(mode="idle"), frame.t)
        if self.runner is None:
            return "off", np.zeros(2)
        if frame.dropout:  # a held estimate: hold the last command, keep the law's memory
            return self.kind, self.runner.u.copy()
        sh = np.array([getattr(frame, f) for f in M.STATE_FIELDS])
        u = self.runner.step(frame.t, sh)
        if self.mode == "safe_stop":
            g = self.params.gains("safe_stop/ramp", SAFE_STOP.gains)
            if abs(frame.beta - 0.5 * np.pi) >= g.lean_final:
                self.events.append(("safe_stop_done", {"beta": frame.beta}))
                self._switch(M.Mode(mode="idle"), frame.t)
                return "off", np.zeros(2)
        return self.kind, u

    def status(self, k: int) -> M.Status:
        task = self.key.split("/")[0] if self.key else ""
        name = self.key.split("/")[1] if self.key else ""
        return M.Status(mode=self.mode, task=task, controller=name, k=k,
                        counters=dict(self.counters), **self.ref_info)


#: the file in the run directory that a restarted controller resumes from
STATE_FILE = "controller.state.json"
_STATE_CHANGES = ("mode", "params_set", "resumed")


def _save_state(path: Path, mm: ModeMachine) -> None:
    try:  # atomic: a restart reads the old state or the new one
        write_atomic(path, json.dumps(mm.snapshot()))
    except OSError:
        pass


def main(argv: list[str] | None = None) -> int:
    """The controller program (started by the launcher)."""
    from .config import load_config, scenario_of
    from .runtime import Program

    cfg = load_config((argv or sys.argv[1:])[0])
    prog = Program("controller", cfg)
    sc = scenario_of(cfg)
    mm = ModeMachine(cfg, sc)  # builds and warms up the laws
    prog.lock_memory()  # --rt only: after the warm-up
    state_file = Path(cfg.run_dir) / STATE_FILE
    if os.environ.get("GYROVER_RESTARTED") and state_file.is_file():
        # the launcher restarted us: go on in the mode, reference and gains we had
        try:
            mm.restore(json.loads(state_file.read_text()))
        except (OSError, ValueError, KeyError, TypeError, CommandError, ParamsError) as e:
            mm.events.append(("resume_failed", {"error": str(e)}))
    _save_state(state_file, mm)
    frames: queue.Queue = queue.Queue()
    lock = threading.Lock()
    lat = prog.samples("sensor_to_command")
    box = {"last_seq": None, "last_status": 0.0}
    T_ns = int(round(sc.sim.control_period * 1e9))

    def answer(f: M.SensorFrame) -> None:
        """One frame -> one command (and the events and status it leads to)."""
        prog.got_first_frame = True
        last_seq = box["last_seq"]
        if last_seq is not None and f.seq > last_seq + 1:
            mm.counters["frame_gaps"] += f.seq - last_seq - 1
        box["last_seq"] = f.seq  # (a restarted sensor server numbers from 0 again)
        mm.counters["frames"] += 1
        with lock:
            kind, u = mm.step(f, M.now_ns())
            events, mm.events = mm.events, []
            if any(k in _STATE_CHANGES for k, _ in events):
                _save_state(state_file, mm)  # rare (a change of mode or gains): a small file
        cmd = M.ActuatorCommand(k=f.k, t=f.t, kind=kind, u1=float(u[0]), u2=float(u[1]),
                                mode=mm.mode, frame_mono_ns=f.mono_ns)
        prog.bus.put("actuator/command", cmd)
        lat.add((cmd.mono_ns - f.mono_ns) * 1e-9)
        for kind_, detail in events:
            prog.event(kind_, detail, t=f.t)
        if f.t - box["last_status"] >= 0.1 or f.t < box["last_status"]:
            box["last_status"] = f.t
            with lock:
                prog.bus.put("status", mm.status(f.k))

    def on_frame(m) -> None:
        if not isinstance(m, M.SensorFrame):
            return
        if cfg.clock == "sim":
            frames.put(m)
        elif M.now_ns() - m.mono_ns < T_ns:
            # real time: answered on the thread that delivered it (no hand-off to another
            # thread: the round trip's tail); a frame older than a period has a newer one
            # behind it, so it is skipped (counted as a gap), no burst of stale answers
            answer(m)

    def on_cmd(m) -> None:
        if not isinstance(m, M.Supervisor):
            return
        with lock:
            r = mm.submit(m)
        prog.bus.put("supervisor/reply", r)

    def on_bad(data: bytes, e: Exception) -> None:
        with lock:
            mm.counters["rejected"] += 1
        prog.event("command_rejected", {"error": f"malformed: {e}"})

    prog.bus.subscribe("sensor/frame", on_frame)
    prog.bus.subscribe("supervisor/command", on_cmd, on_error=on_bad)
    prog.announce_ready()
    while not prog.stopping:
        if cfg.clock == "sim":  # lockstep: every frame, in order, on this thread
            try:
                answer(frames.get(timeout=0.2))
            except queue.Empty:
                continue
        else:
            prog.wait(0.2)
    prog.stats.update(counters=mm.counters, mode=mm.mode)
    prog.close()
    return 0


if __name__ == "__main__":  # pragma: no cover
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    time.sleep(0)
    sys.exit(main())
