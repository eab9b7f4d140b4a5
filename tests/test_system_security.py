"""Unit tests of :mod:`gyrover.system.security`: the access token and the sessions, the Host
names, the :class:`Guard` middleware (Host -> 421, Origin -> 403, token exchange -> 303,
session -> 401) on hand-built ASGI scopes, and the operator leases (:class:`Operators`)."""

import asyncio
import time
from types import SimpleNamespace

import pytest
from starlette.datastructures import Headers
from starlette.responses import PlainTextResponse

from gyrover.system import security
from gyrover.system.security import COOKIE, Guard, Operators, Sessions, host_names

TOKEN = "the-right-access-token-0123"
OWN = "http://127.0.0.1:8000"
PUBLIC = (("GET", "/api/health"), ("POST", "/api/session"))


@pytest.fixture
def env():
    seen, denied = [], []
    sessions = Sessions(TOKEN)

    async def inner(scope, receive, send):
        seen.append(scope)
        if scope["type"] == "websocket":
            return await send({"type": "websocket.accept"})
        await PlainTextResponse("ok")(scope, receive, send)

    guard = Guard(inner, sessions=sessions, host="127.0.0.1", public=PUBLIC,
                  on_deny=denied.append)
    return SimpleNamespace(guard=guard, sessions=sessions, seen=seen, denied=denied)


def scope(path="/", method="GET", *, host="127.0.0.1:8000", origin=None, cookie=None,
          auth=None, query=b"", ws=False, port=8000):
    hdrs = [(k, v) for k, v in (("host", host), ("origin", origin), ("cookie", cookie),
                                ("authorization", auth)) if v is not None]
    s = {"type": "websocket" if ws else "http", "path": path, "root_path": "",
         "query_string": query, "server": ("127.0.0.1", port),
         "headers": [(k.encode(), v.encode()) for k, v in hdrs],
         "extensions": {"websocket.http.response": {}}}
    if not ws:
        s["method"] = method
    return s


def call(guard, sc):  # -> (status, response headers); a WebSocket accept counts as 101
    msgs = []

    async def receive():
        return {"type": "websocket.connect" if sc["type"] == "websocket" else "http.request"}

    async def send(m):
        msgs.append(m)

    asyncio.run(guard(sc, receive, send))
    if msgs[0]["type"] == "websocket.accept":
        return 101, Headers()
    # a refused WebSocket gets a real HTTP response, before any accept
    assert msgs[0]["type"] == ("websocket." * (sc["type"] == "websocket") + "http.response.start")
    return msgs[0]["status"], Headers(raw=msgs[0]["headers"])


@pytest.mark.parametrize("cand", [None, "", TOKEN[:-1], TOKEN + "x", TOKEN.upper(),
                                  " " + TOKEN, "é" * len(TOKEN)])
def test_check_token_refuses_all_but_the_token(cand):
    s = Sessions(TOKEN)
    assert s.check_token(TOKEN) is True
    assert s.check_token(cand) is False


def test_secrets_compared_in_constant_time(monkeypatch):
    real, calls = security.hmac.compare_digest, []
    monkeypatch.setattr(security.hmac, "compare_digest",
                        lambda a, b: calls.append((a, b)) or real(a, b))
    s = Sessions(TOKEN)
    assert s.check_token(TOKEN) and not s.check_token("wrong")
    assert calls == [(TOKEN.encode(), TOKEN.encode()), (b"wrong", TOKEN.encode())]
    sid = s.issue()
    calls.clear()
    assert s.valid(sid) and calls and all(a == sid.encode() for a, _ in calls)


def test_issue_gives_fresh_random_ids_never_the_token():
    with pytest.raises(ValueError):
        Sessions("x" * 15)
    s = Sessions(TOKEN)
    a, b = s.issue(), s.issue()
    assert a != b and TOKEN not in (a, b) and len(a) >= 43
    assert s.valid(a) and s.valid(b)
    for bad in (None, "", TOKEN, a[:-1], "forged-session-id"):
        assert not s.valid(bad)


def test_eviction_forgets_the_oldest_issued():
    s = Sessions(TOKEN, max_sessions=3)
    sids = [s.issue() for _ in range(4)]
    assert [s.valid(x) for x in sids] == [False, True, True, True]
    assert s.valid(sids[1])  # using a session does not keep it: oldest issued goes next
    s.issue()
    assert [s.valid(x) for x in sids] == [False, False, True, True]


def test_host_names_and_hosts_with_port(env):
    assert host_names("127.0.0.1") == host_names("localhost") == {"127.0.0.1", "localhost"}
    assert host_names("::1") == {"[::1]", "127.0.0.1", "localhost"}
    assert host_names("10.0.0.5") == {"10.0.0.5", "localhost"}  # not 127.0.0.1
    assert env.guard.hosts(8000) == {"127.0.0.1:8000", "localhost:8000"}
    assert env.guard.hosts(80) == {"127.0.0.1:80", "localhost:80", "127.0.0.1", "localhost"}
    tls = Guard(None, sessions=env.sessions, tls=True)
    assert "localhost" in tls.hosts(443) and "localhost" not in tls.hosts(80)
    # the port is the listening socket's (from the scope), whatever the OS chose
    assert env.guard.check(scope("/api/health", host="localhost:54321", port=54321)) is None
    assert env.guard.check(scope("/api/health", host="localhost:8000", port=54321))[0] == 421


@pytest.mark.parametrize("host", ["evil.example:8000", "127.0.0.1:8001", "127.0.0.1", None,
                                  "127.0.0.1:8000.evil.example", "[::1]:8000"])
def test_wrong_host_is_421_even_with_the_token(env, host):
    sc = scope("/api/health", host=host, auth=f"Bearer {TOKEN}", query=f"token={TOKEN}".encode())
    status, headers = call(env.guard, sc)
    assert status == 421 and "set-cookie" not in headers
    assert env.seen == [] and env.denied == [421]


@pytest.mark.parametrize("auth, ok", [(f"Bearer {TOKEN}", True), (f"bearer  {TOKEN} ", True),
                                      ("Bearer wrong", False), (f"Basic {TOKEN}", False),
                                      (TOKEN, False), ("", False)])
def test_bearer(env, auth, ok):
    assert env.guard.bearer(Headers({"authorization": auth})) is ok
    sc = scope("/api/status", auth=auth)
    assert call(env.guard, sc)[0] == (200 if ok else 401)
    assert (sc.get("state", {}).get("operator") == "bearer") is ok


def test_cookie_session(env):
    sid = env.sessions.issue()
    assert env.guard.session_of(Headers({"cookie": f"a=b; {COOKIE}={sid}"})) == sid
    sc = scope("/console/", cookie=f"theme=dark; {COOKIE}={sid}")
    assert call(env.guard, sc)[0] == 200 and sc["state"]["operator"] == sid
    for bad in (f"{COOKIE}=forged", f"{COOKIE}={TOKEN}", f"other={sid}", ""):
        assert env.guard.session_of(Headers({"cookie": bad})) is None
        assert call(env.guard, scope("/console/", cookie=bad))[0] == 401
    assert len(env.seen) == 1 and env.denied == [401] * 4


@pytest.mark.parametrize("method, path, ws, origin, cred, status", [
    ("WS", "/ws", True, OWN, "cookie", 101),
    ("WS", "/ws", True, "http://localhost:8000", "bearer", 101),
    ("WS", "/ws", True, None, "cookie", 403),  # a browser always sends Origin
    ("WS", "/ws", True, None, "bearer", 403),  # even with the token
    ("WS", "/ws", True, "http://evil.example", "cookie", 403),
    ("WS", "/ws", True, "https://127.0.0.1:8000", "cookie", 403),  # wrong scheme
    ("WS", "/ws", True, OWN, None, 401),
    ("POST", "/api/command", False, OWN, "cookie", 200),
    ("POST", "/api/command", False, None, "cookie", 403),  # cookie alone: needs Origin
    ("POST", "/api/command", False, None, "bearer", 200),  # scripts
    ("POST", "/api/command", False, "http://evil.example", "bearer", 403),
    ("POST", "/api/command", False, "null", "cookie", 403),
    ("POST", "/api/command", False, OWN, None, 401),
    ("GET", "/api/status", False, "http://evil.example", "cookie", 200),  # safe method
    ("POST", "/api/session", False, None, None, 200),  # public
    ("POST", "/api/session", False, "http://evil.example", None, 403),  # public, still checked
    ("GET", "/api/health", False, None, None, 200),
    ("POST", "/api/health", False, OWN, None, 401),  # public is per (method, path)
])
def test_origin_and_session_rules(env, method, path, ws, origin, cred, status):
    sid = env.sessions.issue()
    sc = scope(path, method, ws=ws, origin=origin, cookie=f"{COOKIE}={sid}" if cred == "cookie"
               else None, auth=f"Bearer {TOKEN}" if cred == "bearer" else None)
    assert call(env.guard, sc)[0] == status
    assert len(env.seen) == (1 if status in (101, 200) else 0)
    assert env.denied == ([] if status in (101, 200) else [status])


def test_foreign_origin_refused_on_options(env):
    sid = env.sessions.issue()
    sc = scope("/api/status", "OPTIONS", origin="http://evil.example", cookie=f"{COOKIE}={sid}")
    assert call(env.guard, sc)[0] == 403


def test_token_exchange_issues_a_session_and_redirects_without_the_token(env):
    q = TOKEN.encode()
    status, h = call(env.guard, scope("/console/", query=b"run=a&token=" + q + b"&x=1"))
    assert status == 303 and h["location"] == "/console/?run=a&x=1"
    assert h["cache-control"] == "no-store" and h["referrer-policy"] == "no-referrer"
    cookie = h["set-cookie"]
    sid = cookie.split(";")[0].removeprefix(f"{COOKIE}=")
    assert env.sessions.valid(sid) and sid != TOKEN and TOKEN not in cookie
    low = cookie.lower()
    assert "httponly" in low and "samesite=strict" in low and "path=/" in low
    assert "secure" not in low and env.seen == []
    assert call(env.guard, scope("/console/", cookie=f"{COOKIE}={sid}"))[0] == 200
    tls = Guard(None, sessions=env.sessions, tls=True).exchange(scope("/", query=b"token=" + q))
    assert tls.status_code == 303 and "secure" in tls.headers["set-cookie"].lower()


@pytest.mark.parametrize("query", [b"token=wrong", b"token=", f"token={TOKEN}&token=x".encode(),
                                   f"token={TOKEN}x".encode()])
def test_wrong_token_is_401_without_a_session(env, query):
    status, h = call(env.guard, scope("/console/", query=query))
    assert status == 401 and "set-cookie" not in h and env.denied == [401] and env.seen == []


def test_exchange_only_for_get_with_a_token(env):
    q = f"token={TOKEN}".encode()
    assert env.guard.exchange(scope("/", "POST", query=q)) is None
    assert env.guard.exchange(scope("/ws", ws=True, query=q)) is None
    assert env.guard.exchange(scope("/", query=b"run=a")) is None
    status, h = call(env.guard, scope("/", "POST", origin=OWN, query=q))
    assert status == 401 and "set-cookie" not in h


@pytest.mark.parametrize("path, loc", [("//evil.example/x", "/"), ("/\\evil.example/x", "/"),
                                       ("\\\\evil.example", "/"), ("/\t/evil", "/%09/evil")])
def test_redirect_never_leaves_the_site(env, path, loc):
    status, h = call(env.guard, scope(path, query=f"token={TOKEN}".encode()))
    assert status == 303 and h["location"] == loc


def test_redirect_keeps_the_requested_path(env):
    sc = scope("/runs/a?b/", query=f"token={TOKEN}".encode())
    sc["raw_path"] = b"/runs/a%3Fb/"
    assert call(env.guard, sc)[1]["location"] == "/runs/a%3Fb/"


def test_first_connection_drives_the_others_watch():
    ops, conn = Operators(), object()
    a, b = ops.join(conn), ops.join()
    assert a != b and ops.conns[a] is conn
    assert (ops.role(a), ops.role(b)) == ("driver", "watcher")
    assert ops.take(b) is False and ops.take(a) is True
    assert ops.leave(b) is False and b not in ops.conns and ops.role(a) == "driver"
    c = ops.join()
    assert ops.leave(a) is True and ops.driver is None
    assert ops.role(c) == "watcher"  # not promoted by itself, but may take over
    assert ops.take(c) is True and ops.take(b) is False and ops.role(c) == "driver"
    ops.leave(c)
    d, e = ops.join(), ops.join()  # nobody drives: the next connection does
    assert (ops.role(d), ops.role(e)) == ("driver", "watcher")


def test_lease_excludes_others_while_held():
    ops = Operators(lease_s=60)
    assert ops.lease(("s1", "http")) is True and ops.role(("s1", "http")) == "driver"
    assert ops.lease(("s2", "http")) is False and ops.lease(("s1", "other")) is False
    cid = ops.join()
    assert ops.role(cid) == "watcher" and ops.take(cid) is False
    assert ops.lease(("s1", "http")) is True  # renewal by the holder


def test_lease_expires_after_lease_s_but_a_connection_holds():
    ops = Operators(lease_s=0.2)
    assert ops.lease("k1") and not ops.lease("k2")
    w = ops.join()
    assert ops.role(w) == "watcher" and not ops.take(w)
    time.sleep(0.25)
    assert ops.lease("k2") and not ops.take(w) and not ops.lease("k1")  # k1 expired, k2 holds
    time.sleep(0.25)
    assert ops.take(w) and ops.role(w) == "driver"
    time.sleep(0.25)  # a connected driver has no lease to expire
    assert not ops.lease("k2") and ops.join() != w and ops.role(w) == "driver"


def _post(guard, chunks, declared=None):
    # POST /api/session with the body in `chunks`; -> (status, bytes the client sent that
    # were read, the body the app saw or None)
    hdrs = [(b"host", b"127.0.0.1:8000"), (b"origin", OWN.encode())]
    if declared is not None:
        hdrs.append((b"content-length", str(declared).encode()))
    sc = {"type": "http", "method": "POST", "path": "/api/session", "root_path": "",
          "query_string": b"", "server": ("127.0.0.1", 8000), "headers": hdrs}
    read, msgs, seen = [0], [], []
    todo = list(chunks)

    async def receive():
        if not todo:
            return {"type": "http.disconnect"}
        c = todo.pop(0)
        read[0] += len(c)
        return {"type": "http.request", "body": c, "more_body": bool(todo)}

    async def send(m):
        msgs.append(m)

    async def app(scope, receive, send):
        from starlette.requests import Request

        seen.append(await Request(scope, receive).body())
        await PlainTextResponse("ok")(scope, receive, send)

    g = Guard(app, sessions=Sessions(TOKEN), public=PUBLIC, on_deny=guard.append,
              max_body=1000)
    asyncio.run(g(sc, receive, send))
    return msgs[0]["status"], read[0], seen[0] if seen else None


def test_a_body_over_the_limit_is_refused_before_it_is_read():
    denied: list = []
    # declared too large: refused with nothing read
    assert _post(denied, [b"x" * 500] * 10, declared=5000) == (413, 0, None)
    # chunked, no length: refused as soon as it passes the limit (3 chunks of 10)
    assert _post(denied, [b"x" * 500] * 10) == (413, 1500, None)
    assert denied == [413, 413]
    # within the limit, in chunks: the app reads it whole
    assert _post(denied, [b'{"token": ', b'"t"}']) == (200, 14, b'{"token": "t"}')
    assert security.MAX_BODY == 64 * 1024


def test_sessions_kept_in_a_store_survive_a_restart(tmp_path):
    store = tmp_path / "sessions.json"
    a = Sessions(TOKEN, max_sessions=2, store=store)
    first, second, third = a.issue(), a.issue(), a.issue()  # the first is evicted
    assert store.stat().st_mode & 0o777 == 0o600
    b = Sessions(TOKEN, max_sessions=2, store=store)  # the restarted server
    assert b.valid(second) and b.valid(third) and not b.valid(first)
    store.write_text("not json")
    assert not Sessions(TOKEN, store=store).valid(second)  # a damaged store: none kept
