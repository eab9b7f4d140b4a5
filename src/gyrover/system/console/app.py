"""The console's web app: the page, one WebSocket for telemetry and commands, downloads.

:func:`create_console_app` builds a Starlette app around a
:class:`~gyrover.system.console.backend.ConsoleBackend`. It can run on its own (see
:mod:`gyrover.cli_console`) or be mounted in the communication server of the
on-board system.

Routes (all behind :class:`gyrover.system.security.Guard`: Host, Origin, session; the
Guard also exchanges ``GET /?token=T`` for the session cookie; mounted in the
communication server, that server's one Guard covers the console too):

=================================  =====================================================
``GET /``                          the page
``GET /static/...``                its scripts (three.js vendored, works offline)
``WS /ws``                         telemetry out (about 50 Hz, latest only), commands in
``GET /api/params``                every run-time gain
``GET /api/runs``                  the runs, with size and summary
``GET /api/runs/{run}/log.mcap``   the flight log
``GET /api/runs/{run}/*.csv``      ``trajectory.csv`` and ``csv/{topic}.csv``: the files of
                                   ``gyrover log export`` (``sim_truth``, ...)
=================================  =====================================================
"""

from __future__ import annotations

import asyncio
import inspect
import json
import re
import time
from pathlib import Path

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import (
    HTMLResponse,
    PlainTextResponse,
    Response,
    StreamingResponse,
)
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from ..messages import TELEMETRY_HZ
from ..security import Guard, Operators, Sessions
from .backend import ConsoleBackend
from .commands import CommandError, Drive, EStop, Heartbeat, TakeControl, parse_command

__all__ = ["create_console_app", "TELEMETRY_HZ"]

STATIC = Path(__file__).parent / "static"
_RUN_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")
_TOPIC_NAME = re.compile(r"^[A-Za-z0-9_]{1,64}$")
#: commands a watcher (not the driving operator) may send
_WATCHER_OK = (Heartbeat, TakeControl, EStop)  # an e-stop: anyone who sees the robot


def _is_estop(text: str) -> bool:
    try:
        obj = json.loads(text)
    except ValueError:
        return False
    return isinstance(obj, dict) and obj.get("type") == "estop"


def _dumps(obj) -> str:
    return json.dumps(obj, allow_nan=False, separators=(",", ":"))


async def _call(fn, *args):
    """Call a backend method that may be a coroutine function."""
    r = fn(*args)
    return await r if inspect.isawaitable(r) else r


class LogError(ValueError):
    """A flight log that cannot be read or exported (one line)."""


def export_file(log: Path, file: str) -> str | None:
    """One file of ``gyrover log export`` for ``log`` (``trajectory.csv`` or
    ``<topic>.csv``) as text, or None if the log has no such topic."""
    import tempfile

    from ..export import export
    from ..recorder import LogError as RecorderLogError
    from ..recorder import read_log

    # only the topic the file needs (the trajectory is the true state): a long log stays cheap
    want = "sim/truth" if file == "trajectory.csv" else None
    try:
        msgs = [m for m in read_log(log)
                if (m[0] == want if want else m[0].replace("/", "_") + ".csv" == file)]
    except RecorderLogError as e:
        raise LogError(str(e)) from None
    if not msgs and want is None:
        return None
    with tempfile.TemporaryDirectory() as d:
        names = export(msgs, d)
        return (Path(d) / file).read_text() if file in names else None


def create_console_app(backend: ConsoleBackend, *, token: str | None = None,
                       host: str = "127.0.0.1", tls: bool = False,
                       runs_root: Path | None = None, max_msgs_per_s: float = 200.0,
                       operators: Operators | None = None):
    """The console as an ASGI app.

    Parameters
    ----------
    backend : ConsoleBackend
        The robot: telemetry source, command sink.
    token : str, optional
        This start's access token: the app comes behind its own
        :class:`~gyrover.system.security.Guard`. None: the bare Starlette app, for a server
        that puts its one Guard around everything (the communication server).
    host : str
        The address the server listens on (the Host and Origin checks take the port from
        the listening socket).
    tls : bool
        Served over HTTPS (then the cookie is ``Secure``).
    operators : Operators, optional
        Who drives, shared with the server's other routes (default: the console's own).
    runs_root : Path, optional
        The directory of the runs (default: the parent of ``backend.run_dir``); nothing
        outside it is ever served.
    max_msgs_per_s : float
        Rate limit of commands per connection (beyond: an error reply, nothing applied).
    """
    root = Path(runs_root if runs_root is not None else Path(backend.run_dir).parent).resolve()
    ops = operators if operators is not None else Operators()

    async def page(request: Request) -> Response:
        html = (STATIC / "index.html").read_text()
        return HTMLResponse(html, headers={
            "Cache-Control": "no-store",
            "Content-Security-Policy": "default-src 'self'; connect-src 'self'; "
                                       "img-src 'self' data:; style-src 'self'; "
                                       "frame-ancestors 'none'",
            "X-Frame-Options": "DENY", "Referrer-Policy": "no-referrer"})

    async def params(request: Request) -> Response:
        return Response(_dumps(await _call(backend.describe_params)),
                        media_type="application/json")

    def run_path(name: str) -> Path:
        if not _RUN_NAME.match(name) or ".." in name:
            raise LookupError
        p = (root / name).resolve()
        f = p / "log.mcap"
        if p.parent != root or not f.is_file() or f.resolve().parent != p:
            raise LookupError  # nothing through a symlink out of the runs directory
        return p

    async def runs(request: Request) -> Response:
        out = []
        cur = Path(backend.run_dir).resolve()
        for d in sorted(root.iterdir()) if root.is_dir() else []:
            try:
                d = run_path(d.name)  # the same rule as the downloads
            except LookupError:
                continue
            f = d / "log.mcap"
            summary = None
            if (d / "summary.json").is_file():
                try:
                    summary = json.loads((d / "summary.json").read_text())
                except (OSError, ValueError):
                    summary = None
            st = f.stat()
            out.append({"run": d.name, "current": d.resolve() == cur, "bytes": st.st_size,
                        "modified": st.st_mtime, "summary": summary})
        return Response(_dumps(out), media_type="application/json")

    def not_found() -> Response:
        return PlainTextResponse("no such run or file\n", status_code=404)

    async def log_file(request: Request) -> Response:
        try:
            d = run_path(request.path_params["run"])
        except LookupError:
            return not_found()
        f = d / "log.mcap"
        size = f.stat().st_size  # the live log grows: serve what is there now

        async def chunks():
            with open(f, "rb") as fh:
                left = size
                while left > 0:
                    b = await asyncio.to_thread(fh.read, min(left, 1 << 20))
                    if not b:
                        break
                    left -= len(b)
                    yield b

        return StreamingResponse(chunks(), media_type="application/octet-stream", headers={
            "Content-Length": str(size),
            "Content-Disposition": f'attachment; filename="{d.name}.mcap"'})


    async def trajectory_csv(request: Request) -> Response:
        try:
            d = run_path(request.path_params["run"])
        except LookupError:
            return not_found()
        try:
            text = await asyncio.to_thread(export_file, d / "log.mcap", "trajectory.csv")
        except LogError as e:
            return PlainTextResponse(f"{e}\n", status_code=422)
        return Response(text, media_type="text/csv", headers={
            "Content-Disposition": f'attachment; filename="{d.name}-trajectory.csv"'})

    async def csv_topic(request: Request) -> Response:
        try:
            d = run_path(request.path_params["run"])
        except LookupError:
            return not_found()
        name = request.path_params["topic"]
        if not _TOPIC_NAME.match(name):
            return not_found()
        try:
            text = await asyncio.to_thread(export_file, d / "log.mcap", f"{name}.csv")
        except LogError as e:
            return PlainTextResponse(f"{e}\n", status_code=422)
        if text is None:
            return not_found()
        return Response(text, media_type="text/csv", headers={
            "Content-Disposition": f'attachment; filename="{d.name}-{name}.csv"'})

    async def ws_endpoint(ws: WebSocket) -> None:
        await ws.accept()
        cid = ops.join(ws)
        run = Path(backend.run_dir).name
        try:
            await ws.send_text(_dumps({"type": "hello", "conn": cid, "role": ops.role(cid),
                                       "run": run, "telemetry_hz": TELEMETRY_HZ,
                                       "params": await _call(backend.describe_params),
                                       "drive_csv": "supervisor_command",
                                       "backend": type(backend).__name__}))
        except WebSocketDisconnect:  # gone before the hello
            ops.leave(cid)
            return
        closed = asyncio.Event()

        async def sender() -> None:
            # the latest sample only, at the console's own rate: a slow browser loses
            # frames, it never slows the robot
            try:
                await stream()
            except (WebSocketDisconnect, RuntimeError):  # the client went away
                closed.set()

        async def stream() -> None:
            last, role = None, None
            period = 1.0 / TELEMETRY_HZ
            while not closed.is_set():
                t0 = time.monotonic()
                m = backend.latest()
                r = ops.role(cid)
                if r != role:
                    role = r
                    await ws.send_text(_dumps({"type": "role", "role": r}))
                if m is not None and m.get("seq") != last:
                    last = m.get("seq")
                    try:
                        await ws.send_text(_dumps({"type": "telemetry", **m}))
                    except ValueError:  # a non-finite number: never sent as NaN
                        pass
                await asyncio.sleep(max(0.0, period - (time.monotonic() - t0)))

        task = asyncio.create_task(sender())
        budget, t_budget = max_msgs_per_s, time.monotonic()
        try:
            while True:
                text = await ws.receive_text()
                now = time.monotonic()
                budget = min(max_msgs_per_s, budget + (now - t_budget) * max_msgs_per_s)
                t_budget = now
                mid = None
                try:
                    if budget >= 1.0:
                        budget -= 1.0
                    elif not (len(text) < 256 and _is_estop(text)):
                        # out of budget; an e-stop (a small message) is never refused
                        raise CommandError("rate limit: too many commands")
                    if len(text) > 65536:
                        raise CommandError("command too long")
                    try:
                        obj = json.loads(text)
                    except ValueError:
                        raise CommandError("not JSON") from None
                    if isinstance(obj, dict):
                        mid = obj.pop("id", None)
                        mid = mid if isinstance(mid, int) else None
                    cmd = parse_command(obj)
                    if isinstance(cmd, TakeControl):
                        if not ops.take(cid):
                            raise CommandError("another operator is driving")
                        reply = {"role": "driver"}
                    elif ops.role(cid) != "driver" and not isinstance(cmd, _WATCHER_OK):
                        raise CommandError("watching only: another operator is driving")
                    else:
                        reply = await _call(backend.submit, cmd, f"page{cid}")
                    await ws.send_text(_dumps({"type": "reply", "id": mid, "ok": True,
                                               **reply}))
                except CommandError as e:
                    await ws.send_text(_dumps({"type": "reply", "id": mid, "ok": False,
                                               "error": str(e)}))
        except WebSocketDisconnect:
            pass
        finally:
            closed.set()
            task.cancel()
            if ops.leave(cid):  # the driver is gone: dead-man
                try:
                    await _call(backend.submit, Drive(type="drive", speed=0.0, turn=0.0),
                                f"page{cid}")
                except CommandError:
                    pass

    async def favicon(request: Request) -> Response:
        return Response(status_code=204)

    routes = [
        Route("/", page),
        Route("/favicon.ico", favicon),
        Route("/api/params", params),
        Route("/api/runs", runs),
        Route("/api/runs/{run}/log.mcap", log_file),
        Route("/api/runs/{run}/trajectory.csv", trajectory_csv),
        Route("/api/runs/{run}/csv/{topic}.csv", csv_topic),
        WebSocketRoute("/ws", ws_endpoint),
        Mount("/static", StaticFiles(directory=STATIC, follow_symlink=False), name="static"),
    ]
    app = Starlette(routes=routes)
    if token is None:
        return app
    return Guard(app, sessions=Sessions(token), host=host, tls=tls)
