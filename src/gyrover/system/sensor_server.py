"""The sensor server: owns the robot (behind :class:`~gyrover.system.hardware.Hardware`),
publishes a sensor frame every control period, applies the actuator commands.

Per period k (time t = k T): sample the sensors and the estimator, publish the frame;
take the controller's command for frame k (lockstep: wait for it; real time: wait until
shortly before the next deadline; if it has not come, the answer to an earlier frame that
came after its own period, counted as ``late_commands``; else the command is held and the
period counted in ``missed_commands``); apply it (the hardware's limits); publish the true state
(simulation); let the period pass. Watchdog: after ``watchdog_periods`` periods without a
command the on-board safety law (the improved balance law, run here through the same
kernels) drives until commands come back. Camera fixes arrive from the communication
server; without them the estimator dead-reckons (flagged). ``python -m
gyrover.system.sensor_server CONFIG`` runs the program.

Real time: absolute CLOCK_MONOTONIC deadlines, hybrid sleep. A wake-up more than a period
late lets the missed periods pass with the held command (the sensors and the estimator
still run at each, no frame is published: no burst); a wake-up more than
:data:`STALL_S` late is a stall of the machine, and the *simulated* robot pauses with it
(counted apart as ``stalls``; a real robot's plant would not pause, nor would a dedicated
computer stall).
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time

import numpy as np

from ..control import get_controller
from ..model import SB
from ..tasks.base import GOAL_TOLERANCE
from . import messages as M
from .config import load_config, scenario_of
from .controller import LawRunner
from .hardware import HardwareError, load_driver
from .laws import SAFE_STOP
from .runtime import Program
from .timing import sleep_until

__all__ = ["main", "SAFETY_LAW", "is_late_answer"]

#: the safety law inside the sensor server
SAFETY_LAW = ("balance", "improved")
#: real time: the command for frame k must arrive this long before the next deadline [ns]
APPLY_MARGIN_NS = 150_000
#: a wake-up later than this is a stall of the machine, counted apart [s]
STALL_S = 0.020
#: at the end of a lockstep run, how long the sensor server keeps its bus open for the
#: recorder to confirm the last Truth (closing a zenoh session drops what its queues hold)
RECORDER_ACK_S = 20.0


def is_late_answer(c: M.ActuatorCommand | None, k: int, last_k: int) -> bool:
    """Whether ``c``, the newest command received, is the late answer to an earlier frame
    than ``k``: it came after its own period, and it is newer than the last command
    applied (frame ``last_k``), so it is fresher than the command held since and applies
    now, one period (or more) late. A real robot's actuator takes the newest command it
    has at its next tick in the same way."""
    return c is not None and last_k < c.k < k


def _safe_state(hw) -> None:
    """Disarm (both motors off) and close the hardware, once."""
    if getattr(hw, "_gyrover_closed", False):
        return
    hw._gyrover_closed = True
    try:
        hw.disarm()
    finally:
        hw.close()


def _state(hw, estimate) -> np.ndarray:
    """The true state where the hardware knows it (simulation), else the estimate."""
    s = hw.truth()
    return np.asarray(estimate if s is None else s, dtype=float)


def main(argv: list[str] | None = None) -> int:
    cfg = load_config((argv or sys.argv[1:])[0])
    prog = Program("sensor", cfg)
    sc = scenario_of(cfg)
    try:
        hw = load_driver(cfg.hardware, sc, engine=cfg.engine)
        hw.open()
    except HardwareError as e:
        prog.event("hardware_error", {"error": str(e)})
        prog.close()
        return 2
    T = hw.control_period
    n_ctrl = int(round(cfg.duration / T))
    safety = LawRunner(get_controller(*SAFETY_LAW), sc.params.as_array(),
                       get_controller(*SAFETY_LAW).gain_vector(), np.zeros(1), cfg.engine)
    # the e-stop's law: the safe-stop ramp (lay the robot onto its side), run here so
    # that an e-stop needs no controller; then the motors off
    estop_law = LawRunner(SAFE_STOP, sc.params.as_array(), SAFE_STOP.gain_vector(),
                          np.zeros(1), cfg.engine)
    estop_lean = SAFE_STOP.gains().lean_final
    hw.warm_up()
    safety.warm_up(sc.s0[:8])
    estop_law.warm_up(sc.s0[:8])
    prog.lock_memory()  # --rt only: after the warm-up
    has_camera = sc.realism is not None and sc.realism.camera and sc.realism.camera_rate > 0
    cam_timeout = (3.0 / sc.realism.camera_rate + sc.realism.camera_latency) if has_camera \
        else math.inf

    cmd_lock = threading.Condition()
    box: dict = {"cmd": None, "ready": set(), "cam_ns": 0, "dropout_until": -1.0}

    def on_cmd(m) -> None:
        if isinstance(m, M.ActuatorCommand):
            with cmd_lock:
                box["cmd"] = m
                cmd_lock.notify_all()

    def on_ready(m) -> None:
        if isinstance(m, M.Ready):
            with cmd_lock:
                box["ready"].add(m.name)
                cmd_lock.notify_all()

    def on_cam(m) -> None:
        if isinstance(m, M.CameraFix):
            box["cam_ns"] = M.now_ns()

    def on_estop(m) -> None:
        if isinstance(m, M.EStop):
            box["estop_reset" if m.reset else "estop_press"] = True

    def on_fault(m) -> None:
        if isinstance(m, M.Fault) and cfg.allow_faults and m.name == "sensor_dropout":
            box["dropout_request"] = float(m.duration)

    prog.bus.subscribe("actuator/command", on_cmd)
    prog.bus.subscribe("ready", on_ready)
    prog.bus.subscribe("robot/camera", on_cam)
    prog.bus.subscribe("fault", on_fault)
    prog.bus.subscribe("safety/estop", on_estop)
    recorded = threading.Event()
    box["recorded_k"] = -1

    def on_event(m) -> None:
        if isinstance(m, M.Event) and m.source == "recorder" and m.kind == "recorded":
            box["recorded_k"] = int(m.detail.get("truth_k", -1))
            if box["recorded_k"] >= box.get("final_k", math.inf):
                recorded.set()

    prog.bus.subscribe("event", on_event)

    # lockstep start: every program has declared its subscriptions
    need = set(cfg.programs) - {"sensor"} if not os.environ.get("GYROVER_RESTARTED") else set()
    t_wait = time.monotonic() + 180.0  # a cold numba cache compiles for a while
    with cmd_lock:
        while not need <= box["ready"] and not prog.stopping and time.monotonic() < t_wait:
            cmd_lock.wait(0.1)
    missing = need - box["ready"]
    if missing:
        prog.event("start_incomplete", {"missing": sorted(missing)})
    prog.event("start", {"n_ctrl": n_ctrl, "control_period": T, "clock": cfg.clock,
                        "hardware": hw.name, "capabilities": dict(hw.capabilities),
                        "config": cfg.model_dump(mode="json", exclude={"token"})})
    import atexit

    atexit.register(_safe_state, hw)  # an error ends the program: the motors off first
    hw.arm()

    counters = {"frames": 0, "commands": 0, "late_commands": 0, "missed_commands": 0,
                "safety_periods": 0,
                "safety_engaged": 0, "stalls": 0, "stall_periods": 0, "overruns": 0,
                "overrun_periods": 0,
                "dropout_periods": 0, "camera_lost_periods": 0, "camera_lost": 0,
                "estop": 0, "estop_periods": 0}
    period_err = prog.samples("sensor_period_error")
    stall_s = prog.samples("stall")
    kind, u = "off", np.zeros(2)
    since_cmd = 0
    last_k = -1  # the frame of the last command applied
    in_safety = False
    estop = False  # latched by an EStop, until a reset
    estimate = None
    max_lean = 0.0
    cam_ok = True
    start_ns = M.now_ns()
    box["cam_ns"] = start_ns + int(1e9)  # grace: the camera's first fixes are on their way
    T_ns = int(round(T * 1e9))
    tele_every = max(1, int(round(1.0 / (M.TELEMETRY_HZ * T))))
    t0_ns = M.now_ns() + 20_000_000
    k = 0
    ended = "duration"
    last_mode = ""

    def truth_msg(kk: int, tt: float, applied: np.ndarray) -> M.Truth | None:
        s = hw.truth()
        if s is None:  # a real robot: no true state (the estimate is in the frames)
            return None
        return M.Truth(k=kk, t=tt, **dict(zip(M.STATE_FIELDS, map(float, s), strict=True)),
                       u1=float(applied[0]), u2=float(applied[1]), kind=hw.kind,
                       safety=in_safety, fallen=hw.fell)

    applied = np.zeros(2)
    dist = sc.task.distance
    ref = sc.ref[:, None]
    goal_tol = float(sc.values.get("goal_tolerance") or GOAL_TOLERANCE)
    d_min, t_goal = math.inf, None
    while k < n_ctrl and not prog.stopping:
        t = k * T
        if cfg.clock == "real":
            deadline = t0_ns + k * T_ns
            wake = sleep_until(deadline)
            late = (wake - deadline) * 1e-9
            period_err.add(late)
            if late > STALL_S and k > 0:
                # a stall of the machine (every process at once, here up to ~1 s under
                # load): the simulated robot is part of the same machine, so it pauses
                # with it rather than roll on uncontrolled; counted and reported apart
                m = int(late // T)
                counters["stalls"] += 1
                counters["stall_periods"] += m
                stall_s.add(late)
                t0_ns += m * T_ns
            elif late > T and k > 0:
                # behind: the missed periods pass with the held command; the sensors and
                # the estimator still run at every one of them (no frame is published)
                m = int(late // T)
                counters["overruns"] += 1
                counters["overrun_periods"] += m
                for _ in range(m):
                    if k >= n_ctrl - 1 or hw.down:
                        break
                    hw.sample(k, k * T)
                    hw.actuate(k * T, kind if not in_safety else "torque", u)
                    if not hw.advance(k * T):
                        break
                    k += 1
                t = k * T
            elif k == 0:
                t0_ns = wake  # the first period starts when the loop does
        # --- camera watchdog (fixes arrive through the communication server)
        if has_camera:
            ok_now = (M.now_ns() - box["cam_ns"]) * 1e-9 < max(cam_timeout, 0.5)
            if ok_now != cam_ok:
                hw.set_camera(ok_now)
                counters["camera_lost"] += 0 if ok_now else 1
                prog.event("camera_ok" if ok_now else "camera_lost", {}, t=t)
                cam_ok = ok_now
            if not cam_ok:
                counters["camera_lost_periods"] += 1
        # --- sensors and estimator (or hold them during a dropout)
        if "dropout_request" in box:
            box["dropout_until"] = t + box.pop("dropout_request")
            prog.event("sensor_dropout", {"until": box["dropout_until"]}, t=t)
        if box.pop("estop_press", False) and not estop:
            estop = True
            counters["estop"] += 1
            estop_law.started = False  # memory from the live estimate
            estop_law.set_ref(np.array([t]))
            prog.event("estop", {}, t=t)
        if box.pop("estop_reset", False) and estop:
            estop = False
            prog.event("estop_reset", {}, t=t)
        dropout = t < box["dropout_until"] and estimate is not None
        if dropout:
            counters["dropout_periods"] += 1
            raw = {}
        else:
            r = hw.sample(k, t)
            estimate, raw = r.estimate, r.raw
        frame = M.SensorFrame(k=k, t=t, **dict(zip(M.STATE_FIELDS, map(float, estimate),
                                                   strict=True)),
                              **raw, dropout=dropout, camera_ok=cam_ok, safety=in_safety,
                              down=hw.down, estop=estop)
        prog.bus.put("sensor/frame", frame)
        counters["frames"] += 1
        # --- the command for this frame
        got, late = None, False
        with cmd_lock:
            if cfg.clock == "sim":
                wait_s = 0.002 if in_safety else 0.5
                t_end = time.monotonic() + wait_s
                while not prog.stopping:
                    c = box["cmd"]
                    if c is not None and c.k == k:
                        got = c
                        break
                    rem = t_end - time.monotonic()
                    if rem <= 0:
                        break
                    cmd_lock.wait(rem)
            else:
                dl = t0_ns + (k + 1) * T_ns - APPLY_MARGIN_NS
                while not prog.stopping:
                    c = box["cmd"]
                    if c is not None and c.k == k:
                        got = c
                        break
                    rem = (dl - M.now_ns()) * 1e-9
                    if rem <= 0:
                        break
                    cmd_lock.wait(min(rem, 0.0005))
                if got is None and is_late_answer(box["cmd"], k, last_k):
                    got, late = box["cmd"], True
        if got is not None:
            counters["late_commands" if late else "commands"] += 1
            last_k = got.k
            since_cmd = 0
            if in_safety:
                in_safety = False
                prog.event("safety_released", {"mode": got.mode}, t=t)
            kind, u = got.kind, np.array([got.u1, got.u2])
            last_mode = got.mode
        else:
            counters["missed_commands"] += 1
            since_cmd += 1
            if since_cmd >= cfg.watchdog_periods and not hw.down and not estop:
                if not in_safety:
                    in_safety = True
                    counters["safety_engaged"] += 1
                    safety.started = False  # memory from the live estimate
                    prog.event("safety_engaged", {"since_command_periods": since_cmd}, t=t)
        if in_safety:
            counters["safety_periods"] += 1
            kind, u = "torque", safety.step(t, estimate)
        if estop:  # latched: the controller's commands are not applied
            counters["estop_periods"] += 1
            if hw.down or abs(estimate[SB] - 0.5 * math.pi) >= estop_lean:
                kind, u = "off", np.zeros(2)  # on its side (or nearly): motors off
            else:
                kind, u = "velocity", estop_law.step(t, estimate)
        try:
            applied = hw.actuate(t, kind, u)
        except Exception as e:  # noqa: BLE001 - a bad command never stops the robot
            prog.event("command_rejected", {"error": str(e)}, t=t)
            applied = hw.actuate(t, "off", np.zeros(2))
        truth = truth_msg(k, t, applied) if k % cfg.truth_every == 0 or k % tele_every == 0 \
            else None
        if k % cfg.truth_every == 0 and truth is not None:
            prog.bus.put("sim/truth", truth)
        if k % tele_every == 0:
            prog.bus.put("telemetry", M.Telemetry(k=k, t=t, frame=frame, truth=truth,
                                                  command=box["cmd"]))
        state = _state(hw, estimate)
        max_lean = max(max_lean, abs(state[SB] - 0.5 * math.pi))
        if dist is not None:
            d = float(dist(state[:, None], ref)[0])
            d_min = min(d_min, d)
            if t_goal is None and d <= goal_tol:
                t_goal = t
        ok = hw.advance(t)
        k += 1
        if not ok:
            ended = "estop" if estop else \
                "rested_on_side" if last_mode in ("safe_stop", "idle") else "fell"
            break
    _safe_state(hw)  # the run is over: motors off, the hardware closed
    t_end = k * T
    final = truth_msg(k, t_end, applied)
    if final is not None:
        prog.bus.put("sim/truth", final)
    s = _state(hw, estimate)
    max_lean = max(max_lean, abs(s[SB] - 0.5 * math.pi))
    summary = {
        "ended": ended if not prog.stopping else "stopped",
        "fell": ended == "fell",
        "t_end": t_end,
        "final_state": dict(zip(M.STATE_FIELDS, map(float, s), strict=True)),
        "max_abs_lean_error": max_lean,
        "state_from": "truth" if hw.truth() is not None else "estimate",
        "hardware": hw.name,
        "counters": counters,
        "wall_s": (M.now_ns() - start_ns) * 1e-9,
    }
    if sc.task.distance is not None:
        summary["final_distance_to_goal"] = float(sc.task.distance(s[:, None], sc.ref[:, None])[0])
        summary["min_distance_to_goal"] = d_min if math.isfinite(d_min) else None
        summary["time_to_goal"] = t_goal
        summary["goal_tolerance"] = goal_tol
    prog.stats.update(summary=summary)
    box["final_k"] = k
    prog.event("run_end", summary, t=t_end)
    if cfg.clock == "sim" and cfg.log is not None and "recorder" in cfg.programs \
            and final is not None:
        # lockstep loses nothing: the recorder confirms the final Truth (k) before this
        # session closes (in real time the per-period streams may drop, and are counted)
        if box["recorded_k"] < k and not recorded.wait(RECORDER_ACK_S):
            prog.event("recorder_behind", {"final_k": k, "recorded_k": box["recorded_k"]},
                       t=t_end)
    else:
        time.sleep(0.05)
    prog.close()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
