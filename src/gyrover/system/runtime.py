"""What every on-board program shares: its bus, signals, events, timing stats, the start."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

from . import messages as M
from .bus import Bus
from .config import RunConfig
from .files import write_atomic
from .timing import HIST_EDGES_MS, Samples

__all__ = ["Program", "NICE", "BEAT_S", "beat_path", "last_beat_ns"]

#: period of every program's liveness beat [s] (the launcher's HANG_S is many of them)
BEAT_S = 0.1


def beat_path(sock_dir: str, name: str) -> str:
    """The file where program ``name`` writes its beat: the monotonic clock [ns]."""
    return os.path.join(sock_dir, f"{name}.beat")


def last_beat_ns(sock_dir: str, name: str) -> int | None:
    """The last beat of program ``name`` (CLOCK_MONOTONIC, one clock for every process on
    the host), or None before its first."""
    try:
        with open(beat_path(sock_dir, name), "rb") as f:
            b = f.read(8)
    except OSError:
        return None
    return int.from_bytes(b, "little") if len(b) == 8 else None

#: scheduling priority: the real-time pair (sensor server, controller) first, where the
#: user may raise priorities (root or CAP_SYS_NICE: as on a robot's computer; else they
#: stay at 0), the others yield the CPU to them under load
NICE = {"sensor": -10, "controller": -10, "recorder": 5, "camera": 3, "comm": 3}


class Program:
    """One on-board program: a :class:`Bus` peer, clean stop on SIGINT/SIGTERM, events,
    timing samples, and ``<run>/<name>.stats.json`` written at the end."""

    def __init__(self, name: str, cfg: RunConfig) -> None:
        self.name = name
        self.cfg = cfg
        if name in NICE:  # before the bus: zenoh's threads inherit it
            try:
                os.nice(NICE[name])
            except OSError:  # not permitted to raise it: the default priority
                pass
        self.rt = _real_time(name) if cfg.rt else {}
        self.stopping = False
        self._stop = threading.Event()
        signal.signal(signal.SIGTERM, self._on_signal)
        signal.signal(signal.SIGINT, self._on_signal)
        self.bus = Bus(cfg.sock_dir, name, lockstep=cfg.clock == "sim")
        self.got_first_frame = False
        self.stats: dict = {"name": name, "pid": os.getpid()}
        self._samples: dict[str, Samples] = {}
        self._beat_fd = os.open(beat_path(cfg.sock_dir, name), os.O_RDWR | os.O_CREAT, 0o600)
        threading.Thread(target=self._beat, name="beat", daemon=True).start()

    def _beat(self) -> None:
        # liveness for the launcher: a stopped (SIGSTOP) or frozen process stops beating
        while not self._stop.wait(BEAT_S):
            os.pwrite(self._beat_fd, time.monotonic_ns().to_bytes(8, "little"), 0)

    def _on_signal(self, signum, frame) -> None:
        self.stopping = True
        self._stop.set()

    def wait(self, timeout: float) -> bool:
        """Sleep up to ``timeout`` s; True if the program is asked to stop."""
        return self._stop.wait(timeout)

    def samples(self, name: str) -> Samples:
        return self._samples.setdefault(name, Samples())

    def event(self, kind: str, detail: dict | None = None, t: float = 0.0) -> None:
        self.bus.put("event", M.Event(source=self.name, kind=kind, detail=detail or {}, t=t))

    def announce_ready(self, until=None) -> None:
        """Publish Ready every 0.2 s (in a thread) until ``until()`` (default: the first
        sensor frame arrived): the sensor server starts the lockstep on everyone's Ready."""
        cond = until or (lambda: self.got_first_frame)

        def loop() -> None:
            while not self.stopping and not cond():
                self.bus.put("ready", M.Ready(name=self.name))
                time.sleep(0.2)

        threading.Thread(target=loop, daemon=True).start()

    def lock_memory(self) -> None:
        """``--rt``: lock the real-time pair's memory (mlockall: what is mapped now, the
        warmed-up loop, and what is mapped later), so that no period waits for a page."""
        if not self.cfg.rt or self.name not in RT_PRIORITY:
            return
        import ctypes

        try:
            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            ok = libc.mlockall(1 | 2) == 0  # MCL_CURRENT | MCL_FUTURE
            self.rt["mlockall"] = "locked" if ok else f"refused: errno {ctypes.get_errno()}"
        except OSError as e:
            self.rt["mlockall"] = f"refused: {e}"

    def close(self) -> None:
        self.stats["timing"] = {k: v.summary() for k, v in self._samples.items()}
        self.stats["histograms"] = {k: v.histogram(HIST_EDGES_MS)
                                    for k, v in self._samples.items()}
        self.stats["decode_errors"] = self.bus.decode_errors
        self.stats["subscriptions"] = list(self.bus.topics)
        self.stats["nice"] = os.nice(0)
        self.stats["rt"] = self.rt
        write_atomic(Path(self.cfg.run_dir) / f"{self.name}.stats.json",
                     json.dumps(self.stats, indent=2, allow_nan=False, default=_plain))
        self.bus.close()


#: --rt: SCHED_FIFO priority of the real-time pair (the others keep their nice levels).
#: One priority for both: the sensor server's wait spins with sched_yield, which under
#: SCHED_FIFO yields only to its own priority (measured: a controller at 49 beside a sensor
#: server at 50 on one CPU never answered in time, 4998 periods of 4998)
RT_PRIORITY = {"sensor": 50, "controller": 50}


def _real_time(name: str) -> dict:
    """For ``--rt`` (a dedicated machine): SCHED_FIFO for the real-time pair (its threads,
    zenoh's too, inherit it). What the system refuses (no root or CAP_SYS_NICE) is said
    in the result, never fatal; the pair's memory is locked after its warm-up
    (:meth:`Program.lock_memory`). Tried and not kept (measured 2026-12-25, AMD EPYC Zen 3,
    2 cores, a 5 s balance run at 1 kHz): pinning the pair to one CPU and the rest to the
    other (2217 of 4999 periods missed)."""
    if name not in RT_PRIORITY:
        return {}
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(RT_PRIORITY[name]))
        return {"sched": f"SCHED_FIFO {RT_PRIORITY[name]}"}
    except (OSError, AttributeError) as e:
        return {"sched": f"refused: {e}"}


def _plain(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)
