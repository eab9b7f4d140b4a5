"""The security of everything that listens for the operator station: one mechanism for the
communication server's own routes and the console's (issue 13).

:class:`Guard` is an ASGI middleware around the whole app. For every HTTP request and every
WebSocket handshake, in this order:

1. **Host.** The ``Host`` header must be the address the server was started on, ``localhost``
   or (for loopback) ``127.0.0.1``, with the port of the listening socket (from the ASGI
   scope, so that it holds when the OS chose the port). Anything else: **421** (a
   DNS-rebinding page reaches the server under its own name and gets nothing).
2. **Origin.** A WebSocket handshake must carry the server's own ``Origin`` (a missing one is
   refused too: browsers always send it), and so must every state-changing request (not
   GET/HEAD/OPTIONS) authenticated by the session cookie; a foreign ``Origin`` is refused on
   any request that is not a plain GET/HEAD. Anything else: **403** (no cross-site
   WebSocket, no cross-site request forgery).
3. **Token -> session.** ``GET PATH?token=T`` with this start's access token issues a new
   random session id (:func:`secrets.token_urlsafe`, never the token) in an HttpOnly,
   SameSite=Strict cookie (``Secure`` over TLS) and redirects (303) to ``PATH`` without the
   token; a wrong token gets 401. Sessions live on the server (:class:`Sessions`).
4. **Session.** Every other route needs a valid session cookie or ``Authorization: Bearer T``
   (scripts); the ``public`` routes (health, the token exchange by POST) excepted. Without:
   **401**, on pages, downloads and the WebSocket alike. A WebSocket is refused *before*
   it is accepted, with a real HTTP 401 (the ASGI ``websocket.http.response`` extension,
   :meth:`starlette.websockets.WebSocket.send_denial_response`; uvicorn >= 0.30 supports it
   for its ``websockets``, ``websockets-sansio`` and ``wsproto`` protocols).

:class:`Operators` is the other half: one driving operator at a time, the others watch.
Comparisons of secrets are constant-time (:func:`hmac.compare_digest`).
"""

from __future__ import annotations

import hmac
import json
import secrets
import threading
import time
from collections.abc import Hashable
from pathlib import Path
from urllib.parse import parse_qsl, quote, urlencode

from starlette.datastructures import Headers
from starlette.responses import PlainTextResponse, RedirectResponse
from starlette.websockets import WebSocket

from .files import write_atomic

__all__ = ["new_token", "Sessions", "Guard", "Operators", "host_names", "COOKIE",
           "SAFE_METHODS", "MAX_BODY"]

#: the session cookie (a random id; the server keeps the ids it issued)
COOKIE = "gyrover_session"
SAFE_METHODS = ("GET", "HEAD", "OPTIONS")
#: Largest HTTP request body [bytes]: commands and the token are a few hundred bytes.
MAX_BODY = 64 * 1024


def new_token() -> str:
    """A fresh random access token (URL-safe, 256 bits)."""
    return secrets.token_urlsafe(32)


def host_names(host: str) -> frozenset[str]:
    """Host names (without port) the server answers to: the address it was started on,
    ``localhost``, and ``127.0.0.1`` with a loopback address; IPv6 in brackets."""
    names = {host, "localhost"}
    if host in ("127.0.0.1", "localhost", "::1"):
        names.add("127.0.0.1")
    return frozenset(f"[{n}]" if ":" in n else n for n in names)


class Sessions:
    """The access token and the session ids issued for it (thread-safe).

    With ``store`` (a file, readable by its owner only), the ids survive a restart of the
    server: they are written there at every issue and read back at the start.
    """

    def __init__(self, token: str, max_sessions: int = 64, store: Path | None = None):
        if len(token) < 16:
            raise ValueError("the access token must have at least 16 characters")
        self._token = token
        self._ids: dict[str, int] = {}
        self._n = 0
        self._max = max_sessions
        self._lock = threading.Lock()
        self._store = store
        if store is not None:
            try:
                ids = json.loads(store.read_text())
            except (OSError, ValueError):
                ids = []
            for sid in ids[-max_sessions:] if isinstance(ids, list) else []:
                if isinstance(sid, str) and sid:
                    self._n += 1
                    self._ids[sid] = self._n

    def _save(self) -> None:  # under the lock
        if self._store is None:
            return
        try:
            write_atomic(self._store, json.dumps(list(self._ids)), private=True)
        except OSError:
            pass  # the sessions still hold in this process

    def check_token(self, candidate: str | None) -> bool:
        return candidate is not None and hmac.compare_digest(candidate.encode(),
                                                             self._token.encode())

    def issue(self) -> str:
        """A new session id (the oldest is forgotten beyond ``max_sessions``)."""
        sid = secrets.token_urlsafe(32)
        with self._lock:
            self._n += 1
            self._ids[sid] = self._n
            while len(self._ids) > self._max:
                self._ids.pop(next(iter(self._ids)))
            self._save()
        return sid

    def valid(self, sid: str | None) -> bool:
        if not sid:
            return False
        with self._lock:
            return any(hmac.compare_digest(sid.encode(), k.encode()) for k in self._ids)


def _cookies(headers: Headers) -> dict[str, str]:
    out: dict[str, str] = {}
    for part in headers.get("cookie", "").split(";"):
        k, _, v = part.strip().partition("=")
        out.setdefault(k, v)
    return out


class Guard:
    """ASGI middleware: Host, Origin, token exchange and session, for HTTP and WebSocket
    (see the module docstring).

    Parameters
    ----------
    app
        The ASGI app behind the guard.
    sessions : Sessions
        The access token and the sessions.
    host : str
        The address the server listens on (``--host``).
    tls : bool
        Served over HTTPS: origins are ``https://``, the cookie is ``Secure``.
    public : iterable of (method, path)
        Routes that need no session (still Host- and Origin-checked).
    on_deny : callable, optional
        Called with the status of every refusal (counters).
    max_body : int
        Largest HTTP request body [bytes]; a larger one gets 413 before the app reads it
        (a declared Content-Length at once, a chunked body as soon as it passes the limit).
    """

    def __init__(self, app, *, sessions: Sessions, host: str = "127.0.0.1", tls: bool = False,
                 public=(), on_deny=None, max_body: int = MAX_BODY):
        self.app, self.sessions, self.tls = app, sessions, tls
        self.max_body = max_body
        self.names = host_names(host)
        self.scheme = "https" if tls else "http"
        self.public = frozenset(public)
        self.on_deny = on_deny

    def hosts(self, port: int) -> set[str]:
        out = {f"{h}:{port}" for h in self.names}
        if port == (443 if self.tls else 80):  # browsers leave out the default port
            out |= set(self.names)
        return out

    def bearer(self, headers: Headers) -> bool:
        auth = headers.get("authorization", "")
        return auth[:7].lower() == "bearer " and self.sessions.check_token(auth[7:].strip())

    def session_of(self, headers: Headers) -> str | None:
        """The valid session id the request carries, or None."""
        sid = _cookies(headers).get(COOKIE)
        return sid if self.sessions.valid(sid) else None

    def check(self, scope) -> tuple[int, str] | None:
        """None if the request may go on, else (status, reason). Sets
        ``scope["state"]["operator"]``: the session id, or "bearer"."""
        headers = Headers(scope=scope)
        ws = scope["type"] == "websocket"
        method = "WS" if ws else scope.get("method", "GET")
        port = (scope.get("server") or ("", 0))[1]
        hosts = self.hosts(port)
        if headers.get("host") not in hosts:
            return 421, "misdirected request: wrong Host header"
        origin = headers.get("origin")
        own = origin is not None and origin in {f"{self.scheme}://{h}" for h in hosts}
        sid = self.session_of(headers)
        bearer = self.bearer(headers)
        if ws and not own:
            return 403, "cross-origin WebSocket refused (Origin must be this server's)"
        if method not in ("GET", "HEAD") and origin is not None and not own:
            return 403, "cross-origin request refused"
        if (method, scope["path"]) in self.public:
            return None
        if not (sid or bearer):
            return 401, "a valid access token is needed (open the URL printed at start)"
        if method not in SAFE_METHODS and origin is None and not bearer:
            # the cookie is the only credential: a browser always sends Origin with it
            return 403, "a state-changing request needs this server's Origin"
        scope.setdefault("state", {})["operator"] = sid or "bearer"
        return None

    def exchange(self, scope):
        """The response to ``GET PATH?token=...`` (a session and a redirect, or 401), or
        None when the request carries no token."""
        if scope["type"] != "http" or scope.get("method") != "GET":
            return None
        q = parse_qsl(scope.get("query_string", b"").decode(errors="replace"),
                      keep_blank_values=True)
        tokens = [v for k, v in q if k == "token"]
        if not tokens:
            return None
        if len(tokens) != 1 or not self.sessions.check_token(tokens[0]):
            return PlainTextResponse("wrong access token\n", status_code=401,
                                     headers={"Cache-Control": "no-store"})
        rest = urlencode([(k, v) for k, v in q if k != "token"])
        loc = scope.get("root_path", "") + scope["path"]
        if not loc.startswith("/") or loc.startswith("//") or "\\" in loc:
            loc = "/"  # never a redirect to another site
        # the decoded path, encoded again: "/runs/a%3Fb/" must not come back as "/runs/a?b/"
        loc = quote(loc, safe="/:@!$&'()*+,;=")
        loc += f"?{rest}" if rest else ""
        r = RedirectResponse(loc, status_code=303, headers={"Cache-Control": "no-store",
                                                            "Referrer-Policy": "no-referrer"})
        r.set_cookie(COOKIE, self.sessions.issue(), httponly=True, samesite="strict",
                     secure=self.tls, path="/")
        return r

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        deny = self.check(scope)
        if deny is None or deny[0] == 401:  # Host and Origin are right
            r = self.exchange(scope)
            if r is not None:
                if r.status_code == 401 and self.on_deny is not None:
                    self.on_deny(401)
                return await r(scope, receive, send)
        if deny is None:
            if scope["type"] == "http":
                receive = await self._bounded_body(scope, receive)
                if receive is None:
                    deny = 413, f"request body over {self.max_body} bytes"
            if deny is None:
                return await self.app(scope, receive, send)
        if self.on_deny is not None:
            self.on_deny(deny[0])
        resp = PlainTextResponse(deny[1] + "\n", status_code=deny[0],
                                 headers={"Cache-Control": "no-store"})
        if scope["type"] == "websocket":
            # a real HTTP response to the handshake, before any accept
            await WebSocket(scope, receive, send).send_denial_response(resp)
        else:
            await resp(scope, receive, send)


    async def _bounded_body(self, scope, receive):
        """A ``receive`` that replays the request's body, read up to ``max_body``; None if
        the body is larger (nothing more is read)."""
        declared = Headers(scope=scope).get("content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > self.max_body):
            return None
        chunks, n = [], 0
        while True:
            msg = await receive()
            if msg["type"] != "http.request":  # the client went away
                return receive
            n += len(msg.get("body", b""))
            if n > self.max_body:
                return None
            chunks.append(msg.get("body", b""))
            if not msg.get("more_body", False):
                break
        body, done = b"".join(chunks), False

        async def replay():
            nonlocal done
            if done:
                return await receive()  # the disconnect, when the app waits for it
            done = True
            return {"type": "http.request", "body": body, "more_body": False}

        return replay


class Operators:
    """Who drives: one operator at a time, the others watch (thread-safe).

    A WebSocket connection (:meth:`join`) drives while it is connected if it was the first,
    or after :meth:`take` once the driver has gone. An HTTP client (:meth:`lease`, keyed by
    its session) drives for ``lease_s`` after its last driving command, so that a script
    that stops does not lock the robot forever.
    """

    def __init__(self, lease_s: float = 2.0):
        self.lease_s = lease_s
        self.driver: Hashable | None = None
        self._until: float | None = None  # None: held while connected
        self.conns: dict[int, object] = {}
        self._n = 0
        self._lock = threading.Lock()

    def _free(self) -> bool:
        return self.driver is None or (self._until is not None
                                       and time.monotonic() > self._until)

    def join(self, conn: object = None) -> int:
        """A new connection; it drives if nobody does."""
        with self._lock:
            self._n += 1
            self.conns[self._n] = conn
            if self._free():
                self.driver, self._until = self._n, None
            return self._n

    def leave(self, cid: int) -> bool:
        """Forget ``cid``; True if it was driving."""
        with self._lock:
            self.conns.pop(cid, None)
            if self.driver == cid:
                self.driver = None
                return True
            return False

    def role(self, cid: Hashable) -> str:
        return "driver" if self.driver == cid else "watcher"

    def take(self, cid: int) -> bool:
        """``cid`` drives, if nobody else does."""
        with self._lock:
            if self.driver == cid or self._free():
                self.driver, self._until = cid, None
                return True
            return False

    def lease(self, key: Hashable) -> bool:
        """An HTTP client's driving command: True (it drives for ``lease_s`` more) if
        nobody else drives."""
        with self._lock:
            if self.driver == key or self._free():
                self.driver, self._until = key, time.monotonic() + self.lease_s
                return True
            return False
