"""The console's security model: one access token per start, HttpOnly sessions, Host and
Origin checks, one driving operator.

* A random token (:func:`new_token`, 256 bits) is printed with the console's URL. The
  first request that carries it (``?token=``, or ``Authorization: Bearer``) gets an
  HttpOnly, SameSite=Strict session cookie; the page then drops the token from its
  address. Every route, the WebSocket and the downloads need the cookie (or the bearer
  token); without it: 401 and nothing is done.
* The ``Host`` header must name the address the server was started on (a DNS-rebinding
  page reaches the server under its own name and is refused); the ``Origin`` of a
  WebSocket and of every non-GET request must be the console's own (no cross-site
  WebSocket).
* Comparisons are constant-time (:func:`hmac.compare_digest`).
"""

from __future__ import annotations

import hmac
import secrets
import threading

__all__ = ["new_token", "Sessions", "host_names", "COOKIE"]

COOKIE = "gyrover_console"  #: not the comm server's own ``gyrover_session``


def new_token() -> str:
    """A fresh random access token (URL-safe, 256 bits)."""
    return secrets.token_urlsafe(32)


def host_names(host: str) -> frozenset[str]:
    """Host names (without port) the server answers to: its address; loopback also as
    ``localhost``; IPv6 in brackets."""
    names = {host}
    if host in ("127.0.0.1", "localhost", "::1"):
        names |= {"127.0.0.1", "localhost"}
    return frozenset(f"[{n}]" if ":" in n else n for n in names)


class Sessions:
    """The access token and the session ids issued for it (thread-safe)."""

    def __init__(self, token: str, max_sessions: int = 64):
        if len(token) < 16:
            raise ValueError("the access token must have at least 16 characters")
        self._token = token
        self._ids: dict[str, int] = {}
        self._n = 0
        self._max = max_sessions
        self._lock = threading.Lock()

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
        return sid

    def valid(self, sid: str | None) -> bool:
        if not sid:
            return False
        with self._lock:
            return any(hmac.compare_digest(sid.encode(), k.encode()) for k in self._ids)
