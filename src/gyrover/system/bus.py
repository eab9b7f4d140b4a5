"""The on-board bus: Eclipse Zenoh peer sessions over Unix-socket endpoints, nothing else.

Each program listens on its own ``unixsock-stream`` socket in the run's socket directory
and connects to every other program's socket (a full mesh; a restarted program
reconnects, zenoh retries the rest). Scouting is off (multicast and gossip): zenoh's
defaults would listen on ``tcp/[::]:0`` and send UDP multicast. The transmit queues are
16 deep (measured: the default 2 with ``CongestionControl.DROP`` dropped up to 28 of
60,000 messages under load, 16 none).

Quality of service: supervising commands, replies and events are reliable and block
rather than drop; the streams (sensor frames, actuator commands, truth, status, telemetry)
drop under congestion in real time (the receiver counts the gaps from ``seq``; a blocked
publisher would stall the control loop behind the slowest subscriber), and block in
lockstep (``--clock sim``), where nothing may be lost.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable
from pathlib import Path

import zenoh

from . import messages as M

__all__ = ["PROGRAMS", "Bus", "socket_path", "zenoh_config"]

#: the on-board programs (each one zenoh peer), and the launcher's own session
PROGRAMS: tuple[str, ...] = ("sensor", "controller", "comm", "camera", "recorder", "launcher")
#: queue depth of every transmit priority
TX_QUEUE = 16
#: topics that may drop under congestion in real time
LOSSY = frozenset({"sensor/frame", "sim/truth", "status", "actuator/command", "telemetry"})


def socket_path(sock_dir: str | Path, name: str) -> str:
    return str(Path(sock_dir) / f"{name}.sock")


def zenoh_config(sock_dir: str | Path, name: str, peers: tuple[str, ...] = PROGRAMS
                 ) -> zenoh.Config:
    """Peer config: listen on our socket, connect to the others', scouting off."""
    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("listen/endpoints",
                   json.dumps([f"unixsock-stream/{socket_path(sock_dir, name)}"]))
    c.insert_json5("connect/endpoints", json.dumps(
        [f"unixsock-stream/{socket_path(sock_dir, p)}" for p in peers if p != name]))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    c.insert_json5("transport/link/tx/queue/size", json.dumps(
        {k: TX_QUEUE for k in ("control", "real_time", "interactive_high", "interactive_low",
                               "data_high", "data", "data_low", "background")}))
    return c


class Bus:
    """One program's zenoh session, typed: ``put(topic, msg)``, ``subscribe(topic, fn)``.

    Parameters
    ----------
    sock_dir : path
        The run's socket directory (short: a Unix socket path has at most 107 bytes).
    name : str
        The program (one of :data:`PROGRAMS`).
    lockstep : bool
        ``--clock sim``: every topic reliable and blocking (nothing dropped).
    prefix : str
        Key-expression prefix of the run (``gyrover``).
    """

    def __init__(self, sock_dir: str | Path, name: str, *, lockstep: bool = False,
                 prefix: str = "gyrover") -> None:
        self.name = name
        self.prefix = prefix
        self.lockstep = lockstep
        self.session = zenoh.open(zenoh_config(sock_dir, name))
        self._pubs: dict[str, zenoh.Publisher] = {}
        self._subs: list = []
        self._seq: dict[str, int] = {}
        self._lock = threading.Lock()
        self.decode_errors = 0
        #: the topics this program subscribes to (in its stats: which streams it receives)
        self.topics: list[str] = []

    def _key(self, topic: str) -> str:
        return f"{self.prefix}/{topic}"

    def publisher(self, topic: str) -> zenoh.Publisher:
        p = self._pubs.get(topic)
        if p is None:
            lossy = topic in LOSSY and not self.lockstep
            p = self.session.declare_publisher(
                self._key(topic),
                congestion_control=(zenoh.CongestionControl.DROP if lossy
                                    else zenoh.CongestionControl.BLOCK),
                reliability=(zenoh.Reliability.BEST_EFFORT if lossy
                             else zenoh.Reliability.RELIABLE),
                express=True,
            )
            self._pubs[topic] = p
        return p

    def put(self, topic: str, msg) -> None:
        """Stamp ``msg`` (seq per topic, mono_ns unless set) and publish it."""
        with self._lock:
            s = self._seq.get(topic, 0)
            self._seq[topic] = s + 1
        msg.seq = s
        if not msg.mono_ns:
            msg.mono_ns = M.now_ns()
        self.publisher(topic).put(M.encode(msg))

    def put_raw(self, topic: str, data: bytes) -> None:
        """Publish bytes as they are (fault tests: malformed messages)."""
        self.publisher(topic).put(data)

    def subscribe(self, topic: str, fn: Callable, *, raw: bool = False,
                  on_error: Callable[[bytes, Exception], None] | None = None) -> None:
        """Call ``fn(msg)`` (or ``fn(topic, bytes)`` with ``raw``) for every message on
        ``topic`` (a key expression under the prefix; ``**`` matches all), on zenoh's
        thread (``Callback(indirect=False)``: the lowest latency; keep ``fn`` short)."""
        plen = len(self.prefix) + 1
        self.topics.append(topic)

        def cb(sample: zenoh.Sample) -> None:
            data = sample.payload.to_bytes()
            if raw:
                fn(str(sample.key_expr)[plen:], data)
                return
            try:
                msg = M.decode(data)
            except M.MessageError as e:
                self.decode_errors += 1
                if on_error is not None:
                    on_error(data, e)
                return
            fn(msg)

        self._subs.append(self.session.declare_subscriber(
            self._key(topic), zenoh.handlers.Callback(cb, indirect=False)))

    def close(self) -> None:
        try:
            for s in self._subs:
                s.undeclare()
            for p in self._pubs.values():
                p.undeclare()
            self.session.close()
        except Exception:  # noqa: BLE001 - closing a session whose peers are gone
            pass
