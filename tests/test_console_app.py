"""The console's server, started as a user would (``gyrover console``), over real sockets:
token -> session cookie, Host and Origin checks, downloads, path traversal, the
WebSocket (telemetry, commands, one driver, dead-man), clean stop."""

import http.client
import json
import signal
import socket
import time
from pathlib import Path

import pytest
from console_proc import ConsoleProcess, log_msgs, wait_for
from mcap.reader import make_reader
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from gyrover.system.recorder import LogError


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    outside = tmp_path_factory.mktemp("outside")
    (outside / "log.mcap").write_text("secret outside the runs")
    (runs / "escape").symlink_to(outside, target_is_directory=True)
    (runs / "linked").mkdir()
    (runs / "linked" / "log.mcap").symlink_to(outside / "log.mcap")
    s = ConsoleProcess(runs)
    yield s
    s.stop()


def raw_get(s, path, headers=None):
    """GET ``path`` exactly as written (no client-side normalisation of '..')."""
    c = http.client.HTTPConnection(s.netloc, timeout=60)
    h = {"Host": s.netloc, **(headers or {})}
    c.putrequest("GET", path, skip_host=True, skip_accept_encoding=True)
    for k, v in h.items():
        c.putheader(k, v)
    c.endheaders()
    r = c.getresponse()
    body = r.read()
    c.close()
    return r.status, dict(r.getheaders()), body


def session(s):
    st, h, _ = raw_get(s, f"/?token={s.token}")
    assert st == 303 and h["location"] == "/"
    cookie = h["set-cookie"]
    assert "HttpOnly" in cookie and "SameSite=strict" in cookie
    return cookie.split(";")[0]


def ws_connect(s, cookie, origin=None, max_queue=None):
    return connect(f"ws://{s.netloc}/ws", origin=origin or f"http://{s.netloc}",
                   additional_headers={"Cookie": cookie} if cookie else {}, open_timeout=10,
                   max_queue=max_queue, close_timeout=2)


def recv_type(ws, kind, timeout=5.0):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        m = json.loads(ws.recv(timeout=timeout), parse_constant=_no_nan)
        if m["type"] == kind:
            return m
    raise AssertionError(f"no {kind} message")


def latest_telemetry(ws):
    """The newest telemetry the client has received (drains what is buffered)."""
    last = recv_type(ws, "telemetry")
    while True:
        try:
            m = json.loads(ws.recv(timeout=0))
        except TimeoutError:
            return last
        if m["type"] == "telemetry":
            last = m


def _no_nan(x):
    raise AssertionError(f"non-JSON constant {x} in a message")


def request(ws, **cmd):
    cmd["id"] = rid = int(time.monotonic_ns() % 1_000_000_000)
    ws.send(json.dumps(cmd))
    t_end = time.monotonic() + 5
    while time.monotonic() < t_end:
        m = json.loads(ws.recv(timeout=5))
        if m["type"] == "reply" and m["id"] == rid:
            return m
    raise AssertionError("no reply")


def test_without_the_token_everything_is_401(server):
    for path in ("/", "/static/console.js", "/api/runs", "/api/params",
                 f"/api/runs/{server.run_dir.name}/log.mcap", "/?token=wrong-token-123456"):
        st, _h, body = raw_get(server, path)
        assert st == 401, path
        assert b"token" in body
    st, _h, _ = raw_get(server, "/api/runs", {"Cookie": "gyrover_session=forged"})
    assert st == 401


def test_the_token_gives_a_session_and_the_page(server):
    cookie = session(server)
    st, h, body = raw_get(server, "/", {"Cookie": cookie})
    assert st == 200 and b'data-testid="estop"' in body
    assert "frame-ancestors 'none'" in h["content-security-policy"]
    st, _h, _ = raw_get(server, "/api/runs", {"Authorization": f"Bearer {server.token}"})
    assert st == 200


def test_host_and_origin_are_checked(server):
    cookie = session(server)
    port = server.netloc.split(":")[1]
    st, _h, _ = raw_get(server, "/", {"Host": f"attacker.example:{port}", "Cookie": cookie})
    assert st == 421  # DNS rebinding: the server answers only to its own name
    with pytest.raises(InvalidStatus) as e:
        ws_connect(server, cookie, origin="http://attacker.example")
    assert e.value.response.status_code == 403  # no cross-site WebSocket


def test_a_wrong_token_gets_401_before_any_message(server):
    # refused in the handshake: no socket is opened, so no command can be sent on it
    for cookie in (None, "gyrover_session=forged-session-id", session(server) + "x"):
        with pytest.raises(InvalidStatus) as e:
            ws_connect(server, cookie)
        assert e.value.response.status_code == 401


@pytest.mark.parametrize("path", [
    "/api/runs/../../../../etc/passwd",
    "/api/runs/..%2F..%2F..%2Fetc/log.mcap",
    "/api/runs/%2e%2e/log.mcap",
    "/api/runs/escape/log.mcap",  # a symlink out of the runs directory
    "/api/runs/linked/log.mcap",  # a log that is a symlink out
    "/api/runs/.hidden/log.mcap",
    "/api/runs/RUN/csv/..%2F..%2Fsecret.csv",
    "/api/runs/RUN/csv/sim_truth%00.csv",
    "/static/../app.py",
    "/static/%2e%2e/app.py",
    "/static/..%2fapp.py",
    "/static/vendor/../../app.py",
])
def test_path_traversal_is_refused(server, path):
    cookie = session(server)
    st, _h, body = raw_get(server, path.replace("RUN", server.run_dir.name), {"Cookie": cookie})
    assert st in (400, 404), (path, st)
    assert b"secret" not in body and b"import" not in body and b"root:" not in body


def test_downloads_serve_the_current_run(server):
    cookie = session(server)
    st, _h, body = raw_get(server, "/api/runs", {"Cookie": cookie})
    runs = json.loads(body)
    assert [r["run"] for r in runs if r["current"]] == [server.run_dir.name]
    assert not {"escape", "linked"} & {r["run"] for r in runs}  # nothing outside the runs directory
    wait_for(lambda: log_msgs(server.log, "sim/truth"), timeout=60)  # a chunk in the log
    st, _h, body = raw_get(server, f"/api/runs/{server.run_dir.name}/log.mcap", {"Cookie": cookie})
    assert st == 200 and body[:5] == b"\x89MCAP"
    st, h, body = raw_get(server, f"/api/runs/{server.run_dir.name}/trajectory.csv",
                          {"Cookie": cookie})
    assert st == 200 and body.startswith(b"t,x,y,alpha,beta,gamma,")
    assert "attachment" in h["content-disposition"]


def test_websocket_telemetry_is_decimated_json(server):
    with ws_connect(server, session(server)) as ws:
        hello = recv_type(ws, "hello")
        assert hello["run"] == server.run_dir.name and "balance" in hello["params"]
        t0 = time.monotonic()
        got = [recv_type(ws, "telemetry") for _ in range(25)]
        rate = 24 / (time.monotonic() - t0)
        seqs = [m["seq"] for m in got]
        assert seqs == sorted(set(seqs))  # each sample once, in order
        assert rate < 60  # decimated: about 50 Hz, never more
        # one message per new robot sample (20 ms of robot time), at most every other one
        # lost (the latest only); under load the robot itself falls behind real time, so
        # there is no lower bound on the wall rate
        assert 24 <= round((got[-1]["t"] - got[0]["t"]) / 0.02) <= 48


def test_a_stalled_client_does_not_slow_the_robot(server):
    cookie = session(server)
    host, port = server.netloc.split(":")
    raw = socket.socket()
    raw.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # fills within a second
    raw.connect((host, int(port)))
    with connect(f"ws://{server.netloc}/ws", sock=raw, origin=f"http://{server.netloc}",
                 additional_headers={"Cookie": cookie}, max_queue=1, close_timeout=1) as stalled, \
            ws_connect(server, cookie) as ws:
        recv_type(stalled, "hello")  # then never reads again: the server's sends back up
        t0 = latest_telemetry(ws)["t"]
        # the robot's loop never waits for a client: its time runs on (3 s of it: by then
        # the stalled socket is full); under load it may fall behind real time by itself,
        # hence a deadline and no rate
        wait_for(lambda: latest_telemetry(ws)["t"] > t0 + 3.0, timeout=90)


def test_one_operator_drives_the_others_watch_and_the_driver_holds_the_deadman(server):
    cookie = session(server)
    with ws_connect(server, cookie) as a:
        role_a = recv_type(a, "hello")["role"]
        if role_a != "driver":
            assert request(a, type="take_control")["ok"]
        with ws_connect(server, cookie) as b:
            assert recv_type(b, "hello")["role"] == "watcher"
            r = request(b, type="goto", x=1.0, y=1.0)
            assert not r["ok"] and "watching" in r["error"]
            assert not request(b, type="take_control")["ok"]
            assert request(a, type="drive", speed=0.5, turn=0.0)["ok"]
            assert recv_type(a, "telemetry")["mode"] in ("manual", "balance")
            wait_for(lambda: latest_telemetry(a)["mode"] == "balance", timeout=3)  # dead-man
            a.close()  # the driver leaves: the watcher may take over
            wait_for(lambda: request(b, type="take_control")["ok"], timeout=3)
            r = request(b, type="set", values={"kp": -3.0})
            assert not r["ok"] and "kp" in r["error"]
            bad = request(b, type="goto", x="far", y=0)
            assert not bad["ok"] and "x" in bad["error"]
            b.send("{not json")
            assert "JSON" in recv_type(b, "reply")["error"]
    st, _h, body = raw_get(server, "/api/params", {"Cookie": cookie})
    assert json.loads(body)["balance"]["kp"]["value"] == 40.0  # the bad value changed nothing


def test_cli_refuses_bad_options_in_one_line(tmp_path, capsys):
    from gyrover.cli import main

    for args, words in ((["--host", "0.0.0.0"], "TLS"), (["--port", "70000"], "port"),
                        (["--time-scale", "nan"], "time-scale"), (["--duration", "-1"], "duration"),
                        (["--tls-cert", str(tmp_path / "x.pem")], "tls")):
        assert main(["console", "--runs", str(tmp_path), *args]) == 2, args
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and words.lower() in err.lower(), err
        assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # refused before anything started


def test_sigterm_stops_cleanly_with_a_closed_log_and_a_summary(tmp_path):
    s = ConsoleProcess(tmp_path)
    wait_for(lambda: raw_get(s, "/")[0] == 401, timeout=60)  # serving

    def logged() -> bool:
        try:
            return len(log_msgs(s.log, "sim/truth")) > 10
        except LogError:  # its first chunk not written yet
            return False

    wait_for(logged, timeout=60)
    assert s.stop(signal.SIGTERM) == 0
    with open(s.log, "rb") as f:
        summary = make_reader(f).get_summary()  # finished: the footer is there
    assert summary is not None and summary.statistics.message_count > 10
    info = json.loads((s.run_dir / "summary.json").read_text())
    assert info["run"] == s.run_dir.name and info["ended"] is None
    assert any(m.kind == "shutdown" for m in log_msgs(s.log, "event"))


def test_a_60_s_manual_drive_leaves_commands_and_response_in_a_log_gyrover_log_exports(
        tmp_path):
    # issue 13's Done-when, on the stand-in robot at 10x real time: 60 s of robot time in
    # about 6 s. The drive is what the page sends: both sticks' values repeated at 20 Hz.
    import csv
    import math
    import subprocess
    import sys

    s = ConsoleProcess(tmp_path / "runs", "--time-scale", "10")
    try:
        with ws_connect(s, session(s)) as ws:
            assert recv_type(ws, "hello")["role"] == "driver"
            t0 = latest_telemetry(ws)["t"]
            t = t0
            while t - t0 < 60.0:  # left turn for 30 s, then right
                ws.send(json.dumps({"type": "drive", "speed": 0.6,
                                    "turn": 0.4 if t - t0 < 30.0 else -0.4}))
                time.sleep(0.05)  # the page's 20 Hz repeat
                t = latest_telemetry(ws)["t"]
            ws.send(json.dumps({"type": "drive", "speed": 0.0, "turn": 0.0}))  # let go
            wait_for(lambda: latest_telemetry(ws)["mode"] == "balance", timeout=10)
    finally:
        s.stop_cleanly()
    out = tmp_path / "csv"
    r = subprocess.run([sys.executable, "-m", "gyrover", "log", "export", str(s.log), "--out",
                        str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    cmds = [row for row in csv.DictReader((out / "supervisor_command.csv").open())
            if row["type"] == "joystick"]
    held = [c for c in cmds if c["deadman"] == "True"]
    # 20 Hz of wall time is 2 per robot second at 10x; under load fewer, never none
    assert len(held) >= 60 and float(held[0]["speed"]) > 0.5
    assert cmds[-1]["deadman"] == "False" and float(cmds[-1]["speed"]) == 0.0  # the let-go
    with (out / "trajectory.csv").open() as f:
        rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
    # the robot's response, in the same log: 60 s driven, left then right
    first = int(held[0]["log_time_ns"])
    truth = list(csv.DictReader((out / "sim_truth.csv").open()))
    driven = [row for row in truth if int(row["log_time_ns"]) >= first]
    t_a, t_b = float(driven[0]["t"]), float(driven[-1]["t"])
    assert t_b - t_a >= 60.0
    seg = [r for r in rows if t_a <= r["t"] <= t_b]
    mid = min(seg, key=lambda r: abs(r["t"] - (t_a + 30.0)))
    assert mid["alpha"] - seg[0]["alpha"] > 2.0 and seg[-1]["alpha"] - mid["alpha"] < -2.0
    path = sum(math.hypot(b["x"] - a["x"], b["y"] - a["y"])
               for a, b in zip(seg[:-1], seg[1:], strict=True))
    assert path > 30.0  # 0.6 of the 1.5 m/s full stick for 60 s: about 54 m
    manual = sum(row["kind"] == "velocity" for row in driven)  # the manual law's plant input
    assert manual > 0.5 * len(driven), (manual, len(driven))


def test_over_tls_the_session_cookie_is_secure_and_origins_are_https(tmp_path):
    # a self-signed pair for 127.0.0.1, made for this test only (tests/data, never a secret)
    import ssl

    import httpx

    data = Path(__file__).parent / "data"
    s = ConsoleProcess(tmp_path, "--tls-cert", str(data / "tls-test-cert.pem"), "--tls-key",
                       str(data / "tls-test-key.pem"))
    try:
        assert s.url.startswith("https://127.0.0.1:")
        with httpx.Client(base_url=s.base, verify=False, timeout=30) as c:
            r = c.get(f"/?token={s.token}", follow_redirects=False)
            assert r.status_code == 303
            flags = [f.strip().lower() for f in r.headers["set-cookie"].split(";")]
            assert "secure" in flags and "httponly" in flags and "samesite=strict" in flags
            sid = r.cookies["gyrover_session"]
            assert sid != s.token
            cookie = {"Cookie": f"gyrover_session={sid}"}
            assert c.get("/api/runs", headers=cookie).status_code == 200
            assert c.get("/api/runs", headers={**cookie, "Host": "attacker.example"}
                         ).status_code == 421
        ctx = ssl.create_default_context()
        ctx.check_hostname, ctx.verify_mode = False, ssl.CERT_NONE
        for origin, status in ((f"http://{s.netloc}", 403), (f"https://{s.netloc}", None)):
            try:
                with connect(f"wss://{s.netloc}/ws", ssl=ctx, origin=origin, open_timeout=30,
                             additional_headers={"Cookie": f"gyrover_session={sid}"}) as ws:
                    assert status is None and recv_type(ws, "hello")["role"]
            except InvalidStatus as e:
                assert e.response.status_code == status
    finally:
        s.stop_cleanly()
