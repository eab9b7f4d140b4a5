"""The communication server: the only program listening where the operator station can
reach it (HTTP + one WebSocket, Starlette on uvicorn, 127.0.0.1 by default), and the relay
of the tripod camera's fixes to the robot.

Security (:mod:`gyrover.system.security`, one :class:`~gyrover.system.security.Guard`
around the whole app, the console's routes included): the Host header must be this
server's (else 421), the Origin of a WebSocket and of a state-changing request too (else
403); the run's access token is exchanged once (``GET PATH?token=``, or ``POST
/api/session``) for a random server-side session id in an HttpOnly, SameSite=Strict
cookie; every route but ``/api/health`` needs that session or ``Authorization: Bearer
TOKEN`` (scripts), else 401, the WebSocket handshake included. One operator drives at a
time (:class:`~gyrover.system.security.Operators`): a WebSocket while it is connected, an
HTTP client for 2 s after its last driving command; the others may read and send
heartbeats. Supervising commands are rate limited per client (token bucket,
``rate_limit`` per second), must carry an increasing ``seq`` per client (a replay is
rejected) and, once the clock offset is known from heartbeats, a station time
``mono_ns`` less than :data:`STALE_S` old. Every rejection is answered, counted and
published as an event.

Seam for the operator console (issue 13): :func:`create_app` ``(bridge, routes=[...])``
builds the Starlette app; :class:`Bridge` is the bus side (``await bridge.command(msg)``,
``bridge.telemetry()`` an asyncio queue of telemetry dicts at about 50 Hz, ``bridge.latest``).
WebSocket ``/ws`` messages (JSON text): client -> server: a supervising command
(``{"type": "mode"|"joystick"|"heartbeat"|"params_get"|"params_set"|"params_describe",
"seq": n, ...}``, fields of :mod:`gyrover.system.messages`); server -> client:
``{"type": "reply", ...}``, ``{"type": "telemetry", ...}``, ``{"type": "event", ...}``.
``python -m gyrover.system.comm_server CONFIG`` runs the program and writes
``<run>/comm.json`` with its URL.
"""

from __future__ import annotations

import asyncio
import json
import os
import socket
import sys
import threading
import time
from collections import deque
from pathlib import Path

import msgspec
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import JSONResponse
from starlette.routing import Route, WebSocketRoute
from starlette.websockets import WebSocket, WebSocketDisconnect

from . import messages as M
from .config import RunConfig, load_config
from .files import write_atomic
from .runtime import Program
from .security import COOKIE, MAX_BODY, Guard, Operators, Sessions, new_token

__all__ = ["Bridge", "create_app", "main", "STALE_S", "COOKIE", "PUBLIC"]

STALE_S = 1.0
#: the routes that need no session (still Host- and Origin-checked)
PUBLIC = (("GET", "/api/health"), ("POST", "/api/session"))
#: commands that only read or keep the link: anyone with a session may send them
_READ_ONLY = (M.Heartbeat, M.ParamsGet, M.ParamsDescribe)
_JSON = msgspec.json.Encoder()


class _Bucket:
    def __init__(self, rate: float) -> None:
        self.rate, self.cap = rate, 2.0 * rate
        self.level, self.t = self.cap, time.monotonic()

    def take(self) -> bool:
        now = time.monotonic()
        self.level = min(self.cap, self.level + (now - self.t) * self.rate)
        self.t = now
        if self.level >= 1.0:
            self.level -= 1.0
            return True
        return False


#: at most this many command_rejected events per second (all are counted)
REJECT_EVENTS_PER_S = 10


def _median(xs) -> int | None:
    return sorted(xs)[len(xs) // 2] if xs else None


class Bridge:
    """The bus side of the communication server (thread-safe into asyncio)."""

    def __init__(self, prog: Program, cfg: RunConfig) -> None:
        self.prog, self.cfg = prog, cfg
        self.loop: asyncio.AbstractEventLoop | None = None
        self.waiters: dict[str, asyncio.Future] = {}
        self.latest: dict = {"truth": None, "frame": None, "command": None, "status": None,
                             "camera": None}
        self.counters = {"accepted": 0, "rejected": 0, "unauthorized": 0, "rate_limited": 0,
                         "replayed": 0, "stale": 0, "malformed": 0, "fault_refused": 0,
                         "not_driver": 0, "forbidden": 0, "misdirected": 0, "too_large": 0,
                         "camera_relayed": 0, "estop": 0}
        self.operators = Operators()
        self.clients: dict[str, dict] = {}
        self._reject_window = [0.0, 0]  # (start of this second, events published in it)
        self.queues: set[asyncio.Queue] = set()
        self.events: deque = deque(maxlen=200)
        self._n = 0
        bus = prog.bus
        bus.subscribe("supervisor/reply", self._on_reply)
        bus.subscribe("camera/fix", self._on_camera)
        # the per-period streams come as one telemetry message at TELEMETRY_HZ
        bus.subscribe("telemetry", self._on_telemetry)
        bus.subscribe("status", lambda m: self.latest.__setitem__("status", m))
        bus.subscribe("event", self._on_event)

    # ---------------------------------------------------------------- bus callbacks
    def _on_telemetry(self, m) -> None:
        if isinstance(m, M.Telemetry):
            self.latest.update(truth=m.truth, frame=m.frame)
            if m.command is not None:
                self.latest["command"] = m.command

    def _on_reply(self, m) -> None:
        if isinstance(m, M.Reply) and self.loop is not None:
            fut = self.waiters.get(m.id)
            if fut is not None:
                self.loop.call_soon_threadsafe(lambda: fut.done() or fut.set_result(m))

    def _on_camera(self, m) -> None:
        if isinstance(m, M.CameraFix):
            self.latest["camera"] = m
            self.counters["camera_relayed"] += 1
            relay = msgspec.structs.replace(m, mono_ns=0)
            self.prog.bus.put("robot/camera", relay)

    def _on_event(self, m) -> None:
        if isinstance(m, M.Event):
            self.events.append(msgspec.to_builtins(m))

    # ----------------------------------------------------------------- commands
    def client(self, name: str) -> dict:
        """A client's state: its last seq, its rate bucket, its clock offsets."""
        return self.clients.setdefault(name, {"seq": 0, "bucket": _Bucket(self.cfg.rate_limit),
                                              "offsets": deque(maxlen=20)})

    def _estop(self, msg: M.EStop, what: str) -> M.Reply:
        """Straight to the sensor server (``safety/estop``), which latches or resets it."""
        self.prog.bus.put("safety/estop", msgspec.structs.replace(msg, mono_ns=0))
        return M.Reply(id=msg.id, ok=True, data={"estop": what})

    def _reject(self, what: str, error: str, cid: str = "") -> M.Reply:
        self.counters[what] += 1
        self.counters["rejected"] += 1
        # every rejection is counted; at most REJECT_EVENTS_PER_S of them become events (a
        # flood must not flood the reliable, blocking event topic too)
        now = time.monotonic()
        if now - self._reject_window[0] >= 1.0:
            self._reject_window = [now, 0]
        if self._reject_window[1] < REJECT_EVENTS_PER_S:
            self._reject_window[1] += 1
            self.prog.event("command_rejected", {"reason": what, "error": error})
        return M.Reply(id=cid, ok=False, error=error)

    async def submit(self, client: str, data: bytes | str, drives=None,
                     operator: str | None = None) -> M.Reply:
        """Check a station message (schema, rate, driver, sequence, age) and forward it.

        ``drives``: a callable that says whether this client may drive now (one operator
        at a time); None when the caller has checked that itself (the console)."""
        st = self.client(client)
        # the rate limit is the operator's (its session or token), whatever client names it
        # uses: a new X-Gyrover-Client header is a new sequence space, not a new budget
        bucket = self.client(operator)["bucket"] if operator else st["bucket"]
        try:
            msg = M.decode_supervisor(data)
        except M.MessageError as e:
            if not bucket.take():
                return self._reject("rate_limited", "rate limit exceeded")
            return self._reject("malformed", f"malformed command: {e}")
        if isinstance(msg, M.EStop) and not msg.reset:
            # any authenticated client, a watcher too, at any rate, in any order: straight
            # to the sensor server, which latches it
            self._n += 1
            msg.id = msg.id or f"c{self._n}"
            self.counters["estop"] += 1
            return self._estop(msg, "latched")
        if not bucket.take():
            return self._reject("rate_limited", "rate limit exceeded")
        if isinstance(msg, M.Fault) and not self.cfg.allow_faults:
            return self._reject("fault_refused", "fault injection is off", msg.id)
        if drives is not None and not isinstance(msg, _READ_ONLY) and not drives():
            return self._reject("not_driver", "watching only: another operator is driving",
                                msg.id)
        if msg.seq <= st["seq"]:
            return self._reject("replayed", f"seq {msg.seq} not after {st['seq']} (replayed "
                                "or out of order)", msg.id)
        now = M.now_ns()
        if isinstance(msg, M.Heartbeat):  # each client's clock is its own
            st["offsets"].append(msg.station_ns - now)
        off = _median(st["offsets"])
        if off is not None and msg.mono_ns and (now + off - msg.mono_ns) * 1e-9 > STALE_S:
            return self._reject("stale", f"stale command ({(now + off - msg.mono_ns) * 1e-9:.2f}"
                                " s old)", msg.id)
        st["seq"] = msg.seq
        self._n += 1
        msg.id = msg.id or f"c{self._n}"
        if isinstance(msg, M.Fault):
            self.prog.bus.put("fault", msg)
            self.counters["accepted"] += 1
            return M.Reply(id=msg.id, ok=True)
        if isinstance(msg, M.EStop):  # the reset: the driver only (checked above)
            self.counters["accepted"] += 1
            return self._estop(msg, "reset")
        # forwarded under an id of this server's: the reply goes to this request, whatever
        # id another client chose; the client gets its own id back
        sid = f"s{self._n}"
        fut = self.loop.create_future()
        self.waiters[sid] = fut
        fwd = msgspec.structs.replace(msg, id=sid, mono_ns=0)
        self.prog.bus.put("supervisor/command", fwd)
        try:
            r = await asyncio.wait_for(fut, 2.0)
        except TimeoutError:
            r = M.Reply(id=sid, ok=False, error="no reply from the controller")
        finally:
            self.waiters.pop(sid, None)
        self.counters["accepted" if r.ok else "rejected"] += 1
        return msgspec.structs.replace(r, id=msg.id)

    # ---------------------------------------------------------------- telemetry
    def telemetry_dict(self) -> dict:
        L = self.latest
        # (no clock offset here: each client has its own, from its heartbeats)
        out: dict = {"type": "telemetry", "robot_ns": M.now_ns(),
                     "counters": dict(self.counters), "events": list(self.events)[-20:]}
        for key in ("truth", "frame", "command", "status", "camera"):
            m = L[key]
            out[key] = None if m is None else msgspec.to_builtins(m)
        return out

    def telemetry(self) -> asyncio.Queue:
        """A queue of telemetry dicts (about 50 Hz; a slow client's queue drops the oldest)."""
        q: asyncio.Queue = asyncio.Queue(maxsize=8)
        self.queues.add(q)
        return q

    async def pump(self) -> None:
        while True:
            await asyncio.sleep(1.0 / M.TELEMETRY_HZ)
            if not self.queues:
                continue
            d = self.telemetry_dict()
            for q in list(self.queues):
                if q.full():
                    q.get_nowait()
                q.put_nowait(d)


def create_app(bridge: Bridge, routes: list | None = None) -> Guard:
    """The app: the supervising API (below) plus ``routes`` (the console's), all behind one
    :class:`~gyrover.system.security.Guard`.

    ``GET /api/health`` (no session), ``POST /api/session`` ({"token"} -> HttpOnly session
    cookie, no session needed), ``GET /api/status``, ``POST /api/command`` (one supervising
    command, JSON; the reply), ``GET /api/params``, ``GET /api/params/describe``, ``WS /ws``.
    A run without a token (``cfg.token`` empty) gets a random one nobody knows: locked.
    """
    # the sessions survive a restart of this program (the run directory's sessions.json)
    sessions = Sessions(bridge.cfg.token or new_token(),
                        store=Path(bridge.cfg.run_dir) / SESSIONS_FILE if bridge.cfg.token
                        else None)
    counter = {401: "unauthorized", 403: "forbidden", 413: "too_large", 421: "misdirected"}

    def denied(status: int) -> None:
        bridge.counters[counter.get(status, "forbidden")] += 1

    async def health(request: Request) -> JSONResponse:
        return JSONResponse({"ok": True})

    async def session(request: Request) -> JSONResponse:
        try:
            body = await request.json()
        except ValueError:
            body = {}
        given = body.get("token") if isinstance(body, dict) else None
        if not sessions.check_token(given if isinstance(given, str) else None):
            denied(401)
            return JSONResponse({"error": "unauthorized"}, status_code=401)
        r = JSONResponse({"ok": True})
        r.set_cookie(COOKIE, sessions.issue(), httponly=True, samesite="strict", path="/")
        return r

    async def status(request: Request) -> JSONResponse:
        return JSONResponse(json.loads(_JSON.encode(bridge.telemetry_dict())))

    def client_of(request) -> tuple[str, str]:
        # the operator (session or bearer) and the client name it chose (its seq space)
        name = request.headers.get("x-gyrover-client", "") or "http"
        return request.scope["state"]["operator"], name

    async def command(request: Request) -> JSONResponse:
        op, name = client_of(request)
        r = await bridge.submit(f"http:{op}:{name}", await request.body(),
                                drives=lambda: bridge.operators.lease((op, name)),
                                operator=f"http:{op}")
        return JSONResponse(msgspec.to_builtins(r), status_code=200 if r.ok else 400)

    async def params(request: Request, kind: str) -> JSONResponse:
        st = bridge.client("params")
        body = json.dumps({"type": kind, "seq": st["seq"] + 1})
        r = await bridge.submit("params", body)
        return JSONResponse(msgspec.to_builtins(r), status_code=200 if r.ok else 400)

    async def params_get(request: Request) -> JSONResponse:
        return await params(request, "params_get")

    async def params_describe(request: Request) -> JSONResponse:
        return await params(request, "params_describe")

    async def ws(websocket: WebSocket) -> None:
        await websocket.accept()  # the Guard has checked Host, Origin and the session
        cid = bridge.operators.join(websocket)
        q = bridge.telemetry()
        client = f"ws{cid}"

        async def sender() -> None:
            while True:
                d = await q.get()
                await websocket.send_text(_JSON.encode(d).decode())

        task = asyncio.create_task(sender())
        try:
            while True:
                data = await websocket.receive_text()
                # it drives if it does, or takes over when nobody does
                r = await bridge.submit(client, data, drives=lambda: bridge.operators.take(cid))
                await websocket.send_text(_JSON.encode(r).decode())
        except WebSocketDisconnect:
            pass
        finally:
            task.cancel()
            bridge.queues.discard(q)
            bridge.operators.leave(cid)

    base = [Route("/api/health", health), Route("/api/session", session, methods=["POST"]),
            Route("/api/status", status), Route("/api/command", command, methods=["POST"]),
            Route("/api/params", params_get), Route("/api/params/describe", params_describe),
            WebSocketRoute("/ws", ws)]
    app = Starlette(routes=base + list(routes or []))
    return Guard(app, sessions=sessions, host=bridge.cfg.host, tls=False, public=PUBLIC,
                 on_deny=denied)


#: the session ids, kept in the run directory so that a restart keeps the consoles in
SESSIONS_FILE = "sessions.json"


def listen_socket(host: str, port: int) -> socket.socket:
    """A listening TCP socket on ``host:port`` (0: any free port); raises OSError."""
    fam = socket.AF_INET6 if ":" in host else socket.AF_INET
    s = socket.socket(fam, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # a restart after kill -9
    try:
        s.bind((host, port))
    except OSError:
        s.close()
        raise
    s.listen(64)
    return s


def main(argv: list[str] | None = None) -> int:
    import uvicorn

    cfg = load_config((argv or sys.argv[1:])[0])
    prog = Program("comm", cfg)
    bridge = Bridge(prog, cfg)
    from .console.robot_backend import console_routes  # the operator console (issue 13)

    app = create_app(bridge, routes=console_routes(bridge, cfg))  # one Guard for both
    if cfg.host not in ("127.0.0.1", "localhost", "::1"):
        prog.event("refused", {"host": cfg.host, "why": "only loopback without TLS"})
        prog.close()
        return 2
    port = cfg.port
    info_file = Path(cfg.run_dir) / "comm.json"
    if not port and os.environ.get("GYROVER_RESTARTED") and info_file.is_file():
        try:  # restarted: the port the consoles already point at
            port = int(json.loads(info_file.read_text())["port"])
        except (OSError, ValueError, KeyError, TypeError):
            port = 0
    try:
        sock = listen_socket(cfg.host, port)
    except OSError as e:
        if port == cfg.port:  # the port asked for: taken
            prog.event("refused", {"port": port, "why": str(e)})
            prog.close()
            return 2
        sock = listen_socket(cfg.host, cfg.port)  # the old port is taken: a new one
        prog.event("port_changed", {"old": port, "why": str(e)})
    config = uvicorn.Config(app, log_level="warning",
                            lifespan="off", ws="websockets-sansio", ws_max_size=MAX_BODY)
    server = uvicorn.Server(config)
    server.install_signal_handlers = lambda: None  # the Program handles SIGTERM/SIGINT

    async def serve() -> None:
        bridge.loop = asyncio.get_running_loop()
        pump = asyncio.create_task(bridge.pump())
        st = asyncio.create_task(server.serve(sockets=[sock]))
        while not server.started:
            await asyncio.sleep(0.01)
            if st.done():
                return
        port = server.servers[0].sockets[0].getsockname()[1]
        info = {"url": f"http://{cfg.host}:{port}/", "port": port, "host": cfg.host}
        write_atomic(info_file, json.dumps(info))
        prog.announce_ready(until=lambda: prog.stopping or prog.got_first_frame)
        while not prog.stopping:
            await asyncio.sleep(0.05)
            if bridge.latest["frame"] is not None:
                prog.got_first_frame = True
        server.should_exit = True
        await st
        pump.cancel()

    asyncio.run(serve())
    prog.stats.update(counters=bridge.counters)
    prog.close()
    return 0


if __name__ == "__main__":  # pragma: no cover
    threading.current_thread().name = "comm"
    sys.exit(main())
