"""The launcher: starts the on-board programs as separate OS processes and supervises them.

* every program is ``python -m gyrover.system.<module> <run>/config.json``, with its output
  in ``<run>/<name>.log`` and ``PR_SET_PDEATHSIG`` = SIGTERM (a killed launcher leaves no
  orphan);
* ``<run>/processes.json``: name, pid and restarts of each program (rewritten on restart);
* a program that dies (non-zero status or a signal) before the end of the run is restarted (at most
  :data:`MAX_RESTARTS` times); the sensor server ends the run (its duration, a fall, a
  safe-stop ending) with a ``run_end`` event;
* SIGINT/SIGTERM to the launcher, or the end of the run: controller, camera and
  communication server get SIGTERM, then the sensor server, the recorder last (it drains
  and closes the log); whatever has not exited after :data:`STOP_TIMEOUT` s is killed.
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from . import messages as M
from .bus import Bus
from .config import RunConfig
from .files import write_atomic
from .runtime import last_beat_ns

__all__ = ["Launcher", "run", "MODULES", "MAX_RESTARTS", "STOP_TIMEOUT"]

MODULES = {"sensor": "sensor_server", "controller": "controller", "camera": "camera",
           "comm": "comm_server", "recorder": "recorder"}
MAX_RESTARTS = 5
#: the launcher keeps at most this many of the programs' events (the log has them all)
MAX_EVENTS = 2000
STOP_TIMEOUT = 5.0
#: a program whose liveness beat is older than this [s] is hung: killed, then restarted
HANG_S = 3.0
#: the wait before restart n (1, 2, ...): RESTART_BACKOFF_S * 2**(n-1), at most 5 s
RESTART_BACKOFF_S = 0.2
STOP_ORDER = ("controller", "camera", "comm", "sensor", "recorder")


def _pdeathsig() -> None:  # runs in the child before exec
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


class Launcher:
    """Start, supervise and stop the programs of one run (see the module docstring)."""

    def __init__(self, cfg: RunConfig) -> None:
        self.cfg = cfg
        self.run_dir = Path(cfg.run_dir)
        self.procs: dict[str, subprocess.Popen] = {}
        self.restarts: dict[str, int] = dict.fromkeys(cfg.programs, 0)
        self.exits: dict[str, list] = {n: [] for n in cfg.programs}
        self.ended = threading.Event()
        self.end_summary: dict | None = None
        self.events: list[dict] = []
        self.events_dropped = 0
        self._stop_requested = False
        self.bus: Bus | None = None
        self.started_ns: dict[str, int] = {}  # when each program's process started
        self.due: dict[str, float] = {}  # program -> when it is restarted (backoff)

    def _start(self, name: str) -> None:
        self.started_ns[name] = time.monotonic_ns()
        log = open(self.run_dir / f"{name}.log", "ab")  # noqa: SIM115 - owned by the child
        cmd = [sys.executable, "-m", f"gyrover.system.{MODULES[name]}",
               str(self.run_dir / "config.json")]
        env = dict(os.environ)
        if self.restarts.get(name):
            env["GYROVER_RESTARTED"] = "1"
        self.procs[name] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                            stdin=subprocess.DEVNULL, preexec_fn=_pdeathsig,
                                            env=env)
        log.close()
        self._write_processes()

    def _write_processes(self) -> None:
        data = {"launcher": {"pid": os.getpid()},
                **{n: {"pid": p.pid, "restarts": self.restarts[n],
                       "module": f"gyrover.system.{MODULES[n]}"}
                   for n, p in self.procs.items()},
                "sock_dir": self.cfg.sock_dir}
        write_atomic(self.run_dir / "processes.json", json.dumps(data, indent=2))

    def _on_event(self, m) -> None:
        if not isinstance(m, M.Event):
            return
        if m.source == "sensor" and m.kind == "run_end":  # whatever the list holds
            self.end_summary = m.detail
            self.ended.set()
        if len(self.events) >= MAX_EVENTS:  # bounded: a long run's events are in its log
            self.events_dropped += 1
            return
        self.events.append({"source": m.source, "kind": m.kind, "t": m.t})

    def request_stop(self, *_args) -> None:
        self._stop_requested = True
        self.ended.set()

    def run(self, timeout: float | None = None) -> dict:
        """Start everything, supervise until the run ends, stop everything; the summary."""
        self.run_dir.mkdir(parents=True, exist_ok=True)
        # private: config.json holds the access token
        write_atomic(self.run_dir / "config.json", self.cfg.model_dump_json(indent=2),
                     private=True)
        old = {s: signal.signal(s, self.request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
        t_start = time.monotonic()
        try:
            self.bus = Bus(self.cfg.sock_dir, "launcher", lockstep=self.cfg.clock == "sim")
            self.bus.subscribe("event", self._on_event)
            for name in ("recorder", *[n for n in self.cfg.programs if n != "recorder"]):
                if name in self.cfg.programs:
                    self._start(name)
            limit = timeout if timeout is not None else (
                self.cfg.duration * (1.5 if self.cfg.clock == "real" else 200.0) + 120.0)
            while not self.ended.wait(0.05):
                if time.monotonic() - t_start > limit:
                    self.events.append({"source": "launcher", "kind": "timeout", "t": 0.0})
                    break
                self._supervise()
        finally:
            self._stop_all()
            for s, h in old.items():
                signal.signal(s, h)
            if self.bus is not None:
                self.bus.close()
            shutil.rmtree(self.cfg.sock_dir, ignore_errors=True)
        return self.summary(time.monotonic() - t_start)

    def _hung(self, name: str, p: subprocess.Popen) -> bool:
        """True (and the program killed) if its beat has stopped for HANG_S."""
        beat = last_beat_ns(self.cfg.sock_dir, name)
        started = self.started_ns.get(name, 0)
        if beat is None or beat < started:  # no beat of this process yet (starting)
            return False
        if time.monotonic_ns() - beat < HANG_S * 1e9:
            return False
        p.kill()
        p.wait()
        self.events.append({"source": "launcher", "kind": f"hung_{name}", "t": 0.0})
        return True

    def _supervise(self) -> None:
        now = time.monotonic()
        for name, when in list(self.due.items()):  # restarts after their backoff
            if now >= when:
                del self.due[name]
                self._start(name)
        for name, p in list(self.procs.items()):
            rc = p.poll()
            if rc is None and self._hung(name, p):
                rc = p.returncode if p.returncode else -9
            if rc is None:
                continue
            self.exits[name].append(rc)
            if rc == 0:  # a program that ends by itself is done (the sensor server: the run)
                del self.procs[name]
                continue
            if self.restarts[name] >= MAX_RESTARTS:
                del self.procs[name]
                self.events.append({"source": "launcher", "kind": f"gave_up_{name}", "t": 0.0})
                continue
            self.restarts[name] += 1
            self.events.append({"source": "launcher", "kind": f"restart_{name}",
                                "t": 0.0, "rc": rc})
            if self.bus is not None:
                self.bus.put("event", M.Event(source="launcher", kind="restart",
                                              detail={"program": name, "rc": rc}))
            del self.procs[name]
            self.due[name] = now + min(RESTART_BACKOFF_S * 2 ** (self.restarts[name] - 1), 5.0)

    def _stop_all(self) -> None:
        for name in STOP_ORDER:
            p = self.procs.get(name)
            if p is None:
                continue
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
            try:
                p.wait(STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
                self.events.append({"source": "launcher", "kind": f"killed_{name}", "t": 0.0})
            self.exits[name].append(p.returncode)

    def summary(self, wall: float) -> dict:
        stats = {}
        for n in self.cfg.programs:
            f = self.run_dir / f"{n}.stats.json"
            if f.exists():
                try:
                    stats[n] = json.loads(f.read_text())
                except ValueError:
                    pass
        s = dict((stats.get("sensor") or {}).get("summary") or self.end_summary or {})
        if not s:
            s = {"ended": "stopped" if self._stop_requested else "incomplete", "fell": None}
        if self._stop_requested:
            s["ended"] = "stopped"
        timing, hist = {}, {}
        for st in stats.values():
            timing.update(st.get("timing") or {})
            hist.update(st.get("histograms") or {})
        out = {
            "mode": self.cfg.mode, "controller": self.cfg.controller, "clock": self.cfg.clock,
            "duration": self.cfg.duration, **s, "timing": timing, "histograms": hist,
            "controller_counters": (stats.get("controller") or {}).get("counters"),
            "comm_counters": (stats.get("comm") or {}).get("counters"),
            "restarts": self.restarts, "exit_codes": self.exits,
            "events": [e for e in self.events if e["kind"] not in ("mode",)][:200],
            "events_dropped": self.events_dropped,
            "run_dir": str(self.run_dir), "log": self.cfg.log,
            "recorded_messages": (stats.get("recorder") or {}).get("messages"),
            "wall_s": wall,
        }
        (self.run_dir / "summary.json").write_text(
            json.dumps(out, indent=2, allow_nan=False, default=str))
        return out


def run(cfg_values: dict, timeout: float | None = None) -> dict:
    """Build a :class:`RunConfig` (a socket directory is made if none is given), run it."""
    v = dict(cfg_values)
    if not v.get("sock_dir"):
        v["sock_dir"] = tempfile.mkdtemp(prefix="gyr-", dir="/tmp")
    cfg = RunConfig(**v)
    return Launcher(cfg).run(timeout)
