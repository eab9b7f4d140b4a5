"""The live system in real time, as a user starts it (``gyrover robot --clock real``), driven
through its communication server: security, supervising commands, the parameter service,
manual drive and the link watchdog, faults with real processes (sensor dropout, controller
and camera killed, recorder killed -9), a fuzz of malformed commands, sockets, clean stop.

One robot serves the whole module (starting six Python processes costs ~20 s here)."""

import json
import os
import signal
import socket
import subprocess
import sys
import time

import httpx
import psutil
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gyrover.system.recorder import read_log

pytestmark = pytest.mark.timeout(300)
TOKEN = "test-token-0123456789"


class Robot:
    def __init__(self, d):
        self.d = d
        self.run = d / "run"
        self.proc = subprocess.Popen(
            # 200 Hz: this shared 2-core machine cannot give six Python programs 1 kHz
            # (docs/performance.md measures 1 kHz apart)
            [sys.executable, "-m", "gyrover", "robot", "--headless", "--clock", "real",
             "--mode", "balance", "--duration", "150", "--set", "control_period=0.005",
             "--allow-faults", "--token", TOKEN,
             "--run-dir", str(self.run), "--log", str(d / "run.mcap"), "--json"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.seq = 0
        t_end = time.monotonic() + 120
        while not (self.run / "comm.json").exists():
            assert self.proc.poll() is None, self.proc.stderr.read()
            assert time.monotonic() < t_end, "communication server did not start"
            time.sleep(0.2)
        self.url = json.loads((self.run / "comm.json").read_text())["url"].rstrip("/")
        self.http = httpx.Client(base_url=self.url, timeout=10.0, transport=_Told(self),
                                 headers={"Authorization": f"Bearer {TOKEN}",
                                          "X-Gyrover-Client": "test"})
        while self.status()["frame"] is None:
            assert time.monotonic() < t_end, "no sensor frames"
            time.sleep(0.2)

    def procs(self):
        return json.loads((self.run / "processes.json").read_text())

    def status(self):
        r = self.http.get("/api/status")
        assert r.status_code == 200, r.text
        return r.json()

    def why_gone(self) -> str:
        """The run's own account once its communication server has gone (the run ended)."""
        f = self.run / "summary.json"
        for _ in range(100):
            if f.exists() or self.proc.poll() is not None:
                break
            time.sleep(0.1)
        s = json.loads(f.read_text()) if f.exists() else {}
        keep = {k: s.get(k) for k in ("ended", "fell", "t_end", "counters", "restarts",
                                     "exit_codes")}
        return f"the robot's run ended: {json.dumps(keep)}; events {s.get('events')}"

    def send(self, **msg):
        self.seq += 1
        msg.setdefault("seq", self.seq)
        return self.http.post("/api/command", content=json.dumps(msg))

    def wait_for(self, pred, timeout=20.0):
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            s = self.status()
            if pred(s):
                return s
            time.sleep(0.1)
        raise AssertionError(f"condition not met; last status {json.dumps(s)[:2000]}")

    def events(self):
        return [e for _, e, _ in _read(self.d / "run.mcap") if getattr(e, "type", "") == "event"
                or _ == "event"]


class _Told(httpx.HTTPTransport):
    """Refused connections mean the run has ended: say how, not only "refused"."""

    def __init__(self, robot):
        super().__init__()
        self.robot = robot

    def handle_request(self, request):
        try:
            return super().handle_request(request)
        except httpx.ConnectError:
            raise AssertionError(self.robot.why_gone()) from None


def _read(path):
    return list(read_log(path))


@pytest.fixture(scope="module")
def robot(tmp_path_factory):
    r = Robot(tmp_path_factory.mktemp("live"))
    yield r
    if r.proc.poll() is None:
        r.proc.send_signal(signal.SIGTERM)
        try:
            r.proc.wait(30)
        except subprocess.TimeoutExpired:
            r.proc.kill()
    for p in r.procs().values():  # nothing may outlive the test
        pid = p.get("pid") if isinstance(p, dict) else None
        if pid and pid != r.proc.pid and psutil.pid_exists(pid):
            os.kill(pid, signal.SIGKILL)


def test_sockets_loopback_only_and_no_udp(robot):
    pids = [p["pid"] for n, p in robot.procs().items() if isinstance(p, dict) and "pid" in p]
    pids.append(robot.proc.pid)
    listening = []
    for pid in pids:
        for c in psutil.Process(pid).net_connections(kind="inet"):
            assert c.type != socket.SOCK_DGRAM, f"pid {pid} has a UDP socket {c}"
            if c.status == psutil.CONN_LISTEN:
                listening.append((pid, c.laddr.ip))
    assert listening, "the communication server must listen"
    assert all(ip in ("127.0.0.1", "::1") for _, ip in listening), listening
    comm = robot.procs()["comm"]["pid"]
    assert {pid for pid, _ in listening} == {comm}  # the only one on a network socket


def test_token_required(robot):
    anon = httpx.Client(base_url=robot.url, timeout=10)
    assert anon.get("/api/health").status_code == 200
    assert anon.get("/api/status").status_code == 401
    before = robot.status()["counters"]["accepted"]
    r = anon.post("/api/command", content=json.dumps({"type": "mode", "mode": "safe_stop",
                                                      "seq": 1}))
    assert r.status_code == 401
    bad = httpx.Client(base_url=robot.url, timeout=10, headers={"Authorization": "Bearer x"})
    assert bad.get("/api/params").status_code == 401
    assert robot.status()["counters"]["accepted"] == before
    assert robot.status()["status"]["mode"] == "balance"
    r = anon.post("/api/session", json={"token": TOKEN})
    assert r.status_code == 200 and "httponly" in r.headers["set-cookie"].lower()
    assert anon.get("/api/status").status_code == 200


def _netloc(robot):
    return robot.url.split("://", 1)[1]


def raw(robot, method, path, headers=None, body=b""):
    """One HTTP request exactly as written (path not normalised, Host as given)."""
    import http.client

    c = http.client.HTTPConnection(_netloc(robot), timeout=30)
    c.putrequest(method, path, skip_host=True, skip_accept_encoding=True)
    for k, v in {"Host": _netloc(robot), **(headers or {})}.items():
        if v is not None:
            c.putheader(k, v)
    if body:
        c.putheader("Content-Length", str(len(body)))
    c.endheaders(body or None)
    r = c.getresponse()
    out = r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()
    c.close()
    return out


def handshake(robot, path, headers):
    """A raw WebSocket opening handshake: the HTTP status of the answer (101: accepted)."""
    host, port = _netloc(robot).split(":")
    h = {"Host": _netloc(robot), "Upgrade": "websocket", "Connection": "Upgrade",
         "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==", "Sec-WebSocket-Version": "13",
         **headers}
    req = f"GET {path} HTTP/1.1\r\n" + "".join(f"{k}: {v}\r\n" for k, v in h.items()
                                               if v is not None) + "\r\n"
    with socket.create_connection((host, int(port)), timeout=30) as s:
        s.sendall(req.encode())
        data = b""
        while b"\r\n\r\n" not in data:
            chunk = s.recv(4096)
            if not chunk:
                break
            data += chunk
    return int(data.split(b" ", 2)[1])


BEARER = {"Authorization": f"Bearer {TOKEN}"}


def own_origin(robot):
    return robot.url  # http://127.0.0.1:PORT


def test_host_header_is_checked_on_every_route_and_the_websocket(robot):
    port = _netloc(robot).split(":")[1]
    ok = {**BEARER, "Origin": own_origin(robot)}
    for host in (f"attacker.example:{port}", "127.0.0.1:1", "attacker.example", ""):
        for path in ("/api/health", "/api/status", "/api/params", "/console/",
                     "/console/api/runs", "/console/static/console.js"):
            st, _h, body = raw(robot, "GET", path, {**BEARER, "Host": host})
            assert st == 421, (host, path, st)  # DNS rebinding gets nothing
            assert b"Host" in body
        for path in ("/ws", "/console/ws"):
            assert handshake(robot, path, {**ok, "Host": host}) == 421, (host, path)
    for host in (f"localhost:{port}", f"127.0.0.1:{port}"):  # its own names
        assert raw(robot, "GET", "/api/status", {**BEARER, "Host": host})[0] == 200


def test_origin_is_checked_on_the_websocket_and_state_changing_requests(robot):
    before = robot.status()["counters"]["accepted"]
    # a missing Origin on the WebSocket is refused too (browsers always send one)
    for origin in ("http://attacker.example", f"https://{_netloc(robot)}",
                   f"http://{_netloc(robot)}.attacker.example", "null", None):
        for path in ("/ws", "/console/ws"):
            assert handshake(robot, path, {**BEARER, "Origin": origin}) == 403, (path, origin)
    cmd = json.dumps({"type": "mode", "mode": "safe_stop", "seq": 10**9}).encode()
    st, _h, _b = raw(robot, "POST", "/api/command",
                     {**BEARER, "Origin": "http://attacker.example"}, cmd)
    assert st == 403
    sid = _session(robot)  # a browser's cookie without its Origin: refused
    st, _h, _b = raw(robot, "POST", "/api/command", {"Cookie": f"gyrover_session={sid}"}, cmd)
    assert st == 403
    assert robot.status()["counters"]["accepted"] == before
    assert robot.status()["status"]["mode"] == "balance"
    assert handshake(robot, "/ws", {**BEARER, "Origin": own_origin(robot)}) == 101


def _session(robot, path="/console/"):
    st, h, _b = raw(robot, "GET", f"{path}?token={TOKEN}")
    assert st == 303 and h["location"] == path, (st, h)
    cookie = h["set-cookie"]
    assert cookie.startswith("gyrover_session=")
    return cookie.split(";")[0].split("=", 1)[1]


def test_the_token_is_exchanged_for_a_random_server_side_session(robot):
    st, h, _b = raw(robot, "GET", f"/console/?token={TOKEN}&x=1")
    assert st == 303 and h["location"] == "/console/?x=1"  # the token leaves the address
    flags = [f.strip().lower() for f in h["set-cookie"].split(";")]
    assert "httponly" in flags and "samesite=strict" in flags and "path=/" in flags
    sids = {_session(robot), _session(robot, "/"), h["set-cookie"].split(";")[0].split("=")[1]}
    r = httpx.post(robot.url + "/api/session", json={"token": TOKEN}, timeout=10)
    assert r.status_code == 200
    sids.add(r.cookies["gyrover_session"])
    assert len(sids) == 4 and TOKEN not in sids and all(len(s) >= 40 for s in sids)
    for sid in sids:  # each one works on the API and the console
        for path in ("/api/status", "/console/api/runs"):
            assert raw(robot, "GET", path, {"Cookie": f"gyrover_session={sid}"})[0] == 200
    for forged in (TOKEN, "x" * 43, ""):  # the token itself is no session
        assert raw(robot, "GET", "/api/status", {"Cookie": f"gyrover_session={forged}"})[0] \
            == 401
    assert httpx.post(robot.url + "/api/session", json={"token": "wrong-token-0123456789"},
                      timeout=10).status_code == 401


def test_a_wrong_or_missing_session_is_401_on_pages_downloads_and_the_websocket(robot):
    before = robot.status()["counters"]["accepted"]
    origin = own_origin(robot)
    wrong = ({}, {"Cookie": "gyrover_session=forged-session-id-0123456789"},
             {"Authorization": "Bearer wrong-token-0123456789"},
             {"Cookie": f"gyrover_session={TOKEN}"})
    for h in wrong:
        for path in ("/api/status", "/api/params", "/api/params/describe", "/console/",
                     "/console/static/console.js", "/console/api/runs",
                     "/console/api/runs/run/log.mcap", "/console/api/runs/run/trajectory.csv"):
            assert raw(robot, "GET", path, h)[0] == 401, (h, path)
        cmd = json.dumps({"type": "mode", "mode": "safe_stop", "seq": 10**9}).encode()
        assert raw(robot, "POST", "/api/command", {**h, "Origin": origin}, cmd)[0] == 401
        for path in ("/ws", "/console/ws", f"/ws?token={TOKEN}"):
            # refused before it is accepted, with a real HTTP 401 (not a 403 or a close)
            assert handshake(robot, path, {**h, "Origin": origin}) == 401, (h, path)
    assert raw(robot, "GET", "/console/?token=wrong-token-0123456789")[0] == 401
    assert raw(robot, "GET", "/api/health")[0] == 200  # the one open route
    assert robot.status()["counters"]["accepted"] == before  # no command got through
    assert robot.status()["counters"]["unauthorized"] > 0
    assert robot.status()["status"]["mode"] == "balance"


def test_one_operator_drives_the_others_watch(robot):
    from websockets.sync.client import connect

    def ws():
        return connect(f"ws://{_netloc(robot)}/ws", origin=own_origin(robot),
                       additional_headers=BEARER, open_timeout=30, close_timeout=2)

    def ask(conn, seq, **cmd):
        conn.send(json.dumps({"seq": seq, **cmd}))
        while True:  # telemetry comes in between
            m = json.loads(conn.recv(timeout=10))
            if m["type"] == "reply":
                return m

    with ws() as a:
        # A drives once the HTTP client's lease (2 s after its last command) is over
        t_end = time.monotonic() + 20
        seq = 0
        while True:
            seq += 1
            r = ask(a, seq, type="mode", mode="balance")
            if r["ok"]:
                break
            assert "driving" in r["error"] and time.monotonic() < t_end, r
            time.sleep(0.2)
        r = robot.send(type="mode", mode="safe_stop")  # another operator, over HTTP
        assert r.status_code == 400 and "another operator is driving" in r.json()["error"]
        with ws() as b:
            r = ask(b, 1, type="mode", mode="safe_stop")
            assert not r["ok"] and "watching" in r["error"]
            now = time.monotonic_ns()
            assert ask(b, 2, type="heartbeat", station_ns=now, mono_ns=now)["ok"]  # may watch
        assert robot.status()["status"]["mode"] == "balance"
    # A has gone: the HTTP client drives again
    robot.wait_for(lambda s: robot.send(type="mode", mode="balance").status_code == 200)


def test_path_traversal_on_downloads_is_refused(robot, tmp_path):
    # the console serves the runs beside the run directory (robot.d); this is outside
    (tmp_path / "log.mcap").write_text("secret outside the runs")
    (robot.d / "escape").symlink_to(tmp_path, target_is_directory=True)
    for path in ("/console/api/runs/../../../../etc/passwd",
                 "/console/api/runs/..%2F..%2F..%2Fetc%2Fpasswd/log.mcap",
                 "/console/api/runs/%2e%2e/log.mcap", "/console/api/runs/escape/log.mcap",
                 "/console/api/runs/run/csv/..%2F..%2Fconfig.csv",
                 "/console/api/runs/run%00/log.mcap", "/console/static/../app.py",
                 "/console/static/%2e%2e/app.py", "/console/static/..%2f..%2fcomm_server.py",
                 "/../etc/passwd", "/console/../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd"):
        st, _h, body = raw(robot, "GET", path, BEARER)
        assert st in (400, 404), (path, st)
        assert b"secret" not in body and b"root:" not in body and b"import" not in body
    st, _h, body = raw(robot, "GET", "/console/api/runs", BEARER)
    assert st == 200 and "escape" not in body.decode()


def test_params_get_describe_set(robot):
    v = robot.http.get("/api/params").json()
    assert v["ok"] and v["data"]["law"] == "balance/improved"
    kp = v["data"]["values"]["kp"]
    desc = robot.http.get("/api/params/describe").json()["data"]["params"]
    assert "description" in desc["kp"] and desc["kp"]["value"] == kp
    r = robot.send(type="params_set", values={"kp": -1.0})
    assert r.status_code == 400 and "kp" in r.json()["error"]
    r = robot.send(type="params_set", values={"nonsense": 1.0})
    assert r.status_code == 400
    assert robot.http.get("/api/params").json()["data"]["values"]["kp"] == kp
    r = robot.send(type="params_set", values={"kp": kp * 1.1})
    assert r.status_code == 200, r.text
    t_end = time.monotonic() + 10  # applied at the next period boundary, not at once
    while robot.http.get("/api/params").json()["data"]["values"]["kp"] != kp * 1.1:
        assert time.monotonic() < t_end, "the accepted set was never applied"
        time.sleep(0.05)


def test_bad_commands_rejected_and_counted(robot):
    c0 = robot.status()["counters"]
    cases = [
        robot.http.post("/api/command", content=b"{not json"),
        robot.send(type="launch_missiles"),
        robot.send(type="mode", mode="fly"),
        robot.send(type="mode", mode="position", goal=[0]),
        robot.send(type="joystick", speed=99.0, turn_rate=0.0),
        robot.send(type="mode", mode="balance", seq=1),  # replayed: seq already used
        robot.send(type="mode", mode="line", line=[1, 1, 1, 1]),
    ]
    assert all(r.status_code == 400 for r in cases), [r.text for r in cases]
    assert all("error" in r.json() and r.json()["error"] for r in cases)
    # stale: once heartbeats give the clock offset, an old station time is refused
    now = time.monotonic_ns()
    assert robot.send(type="heartbeat", station_ns=now, mono_ns=now).status_code == 200
    r = robot.send(type="mode", mode="balance", mono_ns=now - 5_000_000_000)
    assert r.status_code == 400 and "stale" in r.json()["error"]
    c1 = robot.status()["counters"]
    assert c1["rejected"] - c0["rejected"] >= len(cases) + 1
    assert c1["replayed"] > c0["replayed"] and c1["malformed"] > c0["malformed"]
    assert c1["stale"] > c0["stale"]
    assert robot.status()["status"]["mode"] == "balance"


@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
@given(payload=st.one_of(
    st.binary(max_size=64),
    st.dictionaries(st.sampled_from(["type", "mode", "speed", "turn_rate", "seq", "goal",
                                     "values", "deadman", "line", "v"]),
                    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(),
                              st.text(max_size=8), st.lists(st.floats(), max_size=5)),
                    max_size=6).map(lambda d: json.dumps(d).encode())))
def test_fuzzed_commands_never_crash(robot, payload):
    r = robot.http.post("/api/command", content=payload)
    assert r.status_code in (200, 400), r.text
    r.json()


def test_garbage_on_the_bus_is_counted_not_fatal(robot):
    # a foreign peer on the robot's bus (as a crashed or hostile program would be)
    import zenoh

    from gyrover.system.bus import PROGRAMS, socket_path

    sock = robot.procs()["sock_dir"]
    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("listen/endpoints", "[]")
    c.insert_json5("connect/endpoints", json.dumps(
        [f"unixsock-stream/{socket_path(sock, p)}" for p in PROGRAMS if p != "launcher"]))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    before = robot.status()["status"]["counters"]["rejected"]
    with zenoh.open(c) as z:
        time.sleep(1.0)
        for data in (b"", b"\xff\x00garbage", b"\x81\xa4type\xa4mode"):
            for topic in ("supervisor/command", "actuator/command", "sensor/frame"):
                z.put(f"gyrover/{topic}", data)
        time.sleep(1.0)
    s = robot.wait_for(lambda s: s["status"]["counters"]["rejected"] >= before + 3)
    assert s["truth"]["fallen"] is False and s["status"]["mode"] == "balance"


def test_rate_limit(robot):
    c0 = robot.status()["counters"]["rate_limited"]
    flood = httpx.Client(base_url=robot.url, timeout=10,
                         headers={"Authorization": f"Bearer {TOKEN}",
                                  "X-Gyrover-Client": "flood"})
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(16) as ex:  # faster than 50 a second on a loaded machine too
        codes = list(ex.map(lambda _: flood.post("/api/command", content=b"x").json()["error"],
                            range(400)))
    assert any("rate limit" in e for e in codes)
    assert robot.status()["counters"]["rate_limited"] > c0
    time.sleep(2.5)  # the operator's budget refills before the next test's commands


def test_the_rate_limit_is_the_operators_whatever_client_names_it_uses(robot):
    # issue 26, defect 5: rate limits were keyed on the client-chosen X-Gyrover-Client
    # header, so a new name was a new budget
    from concurrent.futures import ThreadPoolExecutor

    def post(i):
        return robot.http.post("/api/command", content=b"x",
                               headers={"X-Gyrover-Client": f"name-{i}"}).json()["error"]

    with ThreadPoolExecutor(16) as ex:
        errors = list(ex.map(post, range(400)))  # every request under a new name
    assert sum("rate limit" in e for e in errors) > 100
    time.sleep(2.5)


def test_fuzz_left_the_robot_up(robot):
    s = robot.status()
    assert s["truth"]["fallen"] is False
    robot.send(type="mode", mode="balance")


def test_manual_drive_then_link_loss_falls_back_to_balance(robot):
    a0 = robot.status()["truth"]["alpha"]
    t_end = time.monotonic() + 4.0
    while time.monotonic() < t_end:  # the operator holds the sticks: heartbeat + joystick
        r = robot.send(type="joystick", speed=0.4, turn_rate=0.5, deadman=True)
        assert r.status_code == 200, r.text
        time.sleep(0.1)
    s = robot.status()
    assert s["status"]["mode"] == "manual"
    assert s["command"]["kind"] == "velocity"
    assert abs(s["truth"]["alpha"] - a0) > 0.5  # it turned (0.5 rad/s asked)
    s = robot.wait_for(lambda s: s["status"]["mode"] == "balance", timeout=10)
    assert s["status"]["counters"]["link_lost"] >= 1
    assert s["truth"]["fallen"] is False


def test_deadman_release_returns_to_balance(robot):
    robot.send(type="joystick", speed=0.3, turn_rate=0.0, deadman=True)
    robot.wait_for(lambda s: s["status"]["mode"] == "manual")
    robot.send(type="joystick", speed=0.0, turn_rate=0.0, deadman=False)
    robot.wait_for(lambda s: s["status"]["mode"] == "balance", timeout=5)


def test_sensor_dropout_is_flagged_and_held(robot):
    # 0.3 s: the estimator restarts its filters from the readings after the gap (stepped
    # over it, they felled the robot: docs/system.md)
    r = robot.send(type="fault", name="sensor_dropout", duration=0.3)
    assert r.status_code == 200, r.text
    robot.wait_for(lambda s: any(e["kind"] == "sensor_dropout" for e in s["events"]))
    robot.wait_for(lambda s: not s["frame"]["dropout"], timeout=5)
    time.sleep(1.0)
    assert robot.status()["truth"]["fallen"] is False  # flagged frames: in the log, below


def test_position_mode_then_camera_killed_dead_reckons(robot):
    r = robot.send(type="mode", mode="position", goal=[0.0, 0.0])
    assert r.status_code == 200, r.text
    robot.wait_for(lambda s: s["status"]["mode"] == "position" and s["frame"]["camera_ok"])
    cam = robot.procs()["camera"]["pid"]
    os.kill(cam, signal.SIGKILL)
    robot.wait_for(lambda s: not s["frame"]["camera_ok"], timeout=10)
    # the launcher restarts it; fixes come back
    robot.wait_for(lambda s: s["frame"]["camera_ok"], timeout=60)
    assert robot.procs()["camera"]["restarts"] >= 1
    assert robot.status()["truth"]["fallen"] is False


def test_controller_killed_safety_law_then_takeover(robot):
    robot.send(type="mode", mode="balance")
    robot.wait_for(lambda s: s["status"]["mode"] == "balance")
    time.sleep(3.0)  # balancing, not in the transient of the mode change (docs/system.md)
    robot.wait_for(lambda s: abs(s["truth"]["beta"] - 1.5707963) < 0.05)
    pid = robot.procs()["controller"]["pid"]
    os.kill(pid, signal.SIGKILL)
    robot.wait_for(lambda s: s["frame"]["safety"], timeout=10)
    # restarted by the launcher, the new controller takes over from the live state
    s = robot.wait_for(lambda s: not s["frame"]["safety"] and robot.procs()["controller"]["pid"]
                       != pid, timeout=90)
    assert s["truth"]["fallen"] is False
    time.sleep(2.0)
    assert robot.status()["truth"]["fallen"] is False


def test_a_killed_controller_comes_back_in_its_mode_with_its_goal(robot):
    # issue 26, defect 3: it came back in the start-up mode with the start-up goal
    r = robot.send(type="mode", mode="position", goal=[0.5, -0.5])
    assert r.status_code == 200, r.text
    robot.wait_for(lambda s: s["status"]["mode"] == "position")
    pid = robot.procs()["controller"]["pid"]
    t_kill = time.monotonic_ns()
    os.kill(pid, signal.SIGKILL)
    # the new controller says so (an event), and its status is the mode and goal it had

    def resumed_events(s):  # this restart's (an earlier test's restart resumed balance)
        return [e for e in s["events"] if e.get("source") == "controller"
                and e.get("kind") == "resumed" and e.get("mono_ns", 0) > t_kill]

    s = robot.wait_for(resumed_events, timeout=90)
    resumed = resumed_events(s)[-1]
    assert resumed["detail"]["mode"] == "position"
    s = robot.wait_for(lambda s: not s["frame"]["safety"], timeout=10)
    assert s["status"]["mode"] == "position" and s["status"]["goal"] == [0.5, -0.5]
    robot.send(type="mode", mode="balance")
    robot.wait_for(lambda s: s["status"]["mode"] == "balance")


def test_a_killed_communication_server_comes_back_on_its_port_with_its_sessions(robot):
    # issue 26, defect 10: kill -9 gave it a new port (the printed URL and every open
    # console pointed at a dead port) and lost the sessions
    r = robot.http.post("/api/session", content=json.dumps({"token": TOKEN}),
                        headers={"Authorization": ""})
    assert r.status_code == 200
    sid = r.cookies["gyrover_session"]
    port = json.loads((robot.run / "comm.json").read_text())["port"]
    pid = robot.procs()["comm"]["pid"]
    os.kill(pid, signal.SIGKILL)
    t_end = time.monotonic() + 60
    while True:  # refused while it is down: polled here, not through robot.status()
        try:
            st = httpx.get(robot.url + "/api/status", cookies={"gyrover_session": sid},
                           timeout=2.0)
            break
        except httpx.HTTPError:
            assert time.monotonic() < t_end, "the communication server did not come back"
            time.sleep(0.2)
    assert robot.procs()["comm"]["pid"] != pid
    assert json.loads((robot.run / "comm.json").read_text())["port"] == port
    assert st.status_code == 200 and st.json()["frame"] is not None  # the old session
    assert (robot.run / "sessions.json").stat().st_mode & 0o777 == 0o600


def test_a_stopped_controller_is_found_hung_killed_and_restarted(robot):
    # issue 26, defect 10: SIGSTOP of the controller for 15 s was never detected
    robot.send(type="mode", mode="balance")
    robot.wait_for(lambda s: s["status"]["mode"] == "balance")
    pid = robot.procs()["controller"]["pid"]
    os.kill(pid, signal.SIGSTOP)
    try:
        robot.wait_for(lambda s: s["frame"]["safety"], timeout=10)  # no commands: held
        s = robot.wait_for(lambda s: robot.procs()["controller"]["pid"] != pid
                           and not s["frame"]["safety"], timeout=60)
    finally:
        if psutil.pid_exists(pid):
            os.kill(pid, signal.SIGCONT)
    assert s["truth"]["fallen"] is False
    assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE


def test_one_clients_clock_does_not_make_anothers_commands_stale(robot):
    # issue 26, defect 6: one clock offset for every client; a client whose clock ran
    # 10 s ahead made every other client's timed commands stale
    def post(name, msg):
        return robot.http.post("/api/command", content=json.dumps(msg),
                               headers={"X-Gyrover-Client": name})

    now = time.monotonic_ns()  # the robot's clock (this host's CLOCK_MONOTONIC)
    for i in range(3):
        assert post("clock-ahead", {"type": "heartbeat", "seq": i + 1,
                                    "station_ns": now + 10 ** 10}).status_code == 200
    r = post("clock-right", {"type": "params_get", "seq": 1, "mono_ns": time.monotonic_ns()})
    assert r.status_code == 200, r.text
    # the client with its clock 10 s ahead: its own command, stamped by the robot's clock,
    # is 10 s old by its own offset
    r = post("clock-ahead", {"type": "params_get", "seq": 4, "mono_ns": time.monotonic_ns()})
    assert r.status_code == 400 and "stale" in r.text


def test_a_console_pages_stale_command_is_refused_by_its_own_clock(robot):
    # issue 26, defect 6: console commands carried no time and were never checked for
    # staleness; now each page's commands carry its clock (client_ms), each page its own
    # offset (a page's clock is its performance.now(): any origin)
    from websockets.sync.client import connect

    def ask(conn, **cmd):
        conn.send(json.dumps(cmd))
        while True:
            m = json.loads(conn.recv(timeout=10))
            if m["type"] == "reply":
                return m

    with connect(f"ws://{_netloc(robot)}/console/ws", origin=own_origin(robot),
                 additional_headers=BEARER, open_timeout=30, close_timeout=2) as page:
        page_ms = 5_000_000.0  # this page's clock, far from the robot's
        for i in range(3):
            assert ask(page, type="heartbeat", client_ms=page_ms + i)["ok"]
        r = ask(page, type="mode", mode="balance", client_ms=page_ms - 5000.0)  # 5 s old
        assert not r["ok"] and "stale" in r["error"], r
        r = ask(page, type="mode", mode="balance", client_ms=page_ms + 10.0)  # just sent
        assert r["ok"] or "driving" in r["error"], r


def test_recorder_killed_log_reads_back(robot):
    log = robot.d / "run.mcap"
    pid = robot.procs()["recorder"]["pid"]
    time.sleep(0.5)
    t_kill = time.monotonic_ns()
    os.kill(pid, signal.SIGKILL)
    msgs = _read(log)
    assert len(msgs) > 1000
    last = max(ns for _, _, ns in msgs)
    assert (t_kill - last) * 1e-9 < 0.25  # at most one flush period (100 ms) lost, plus slack
    robot.wait_for(lambda s: robot.procs()["recorder"]["restarts"] >= 1, timeout=30)


def test_sigterm_clean_stop_no_orphans(robot):
    procs = robot.procs()
    robot.proc.send_signal(signal.SIGTERM)
    out, err = robot.proc.communicate(timeout=60)
    assert robot.proc.returncode == 0, err
    summary = json.loads(out)
    assert summary["ended"] == "stopped" and summary["fell"] is False
    assert summary["restarts"]["controller"] >= 1 and summary["restarts"]["camera"] >= 1
    for q in ("sensor_period_error", "sensor_to_command"):  # the timing histograms
        assert summary["timing"][q]["n"] > 100 and summary["timing"][q]["p99_ms"] > 0
        assert sum(summary["histograms"][q]["counts"]) == summary["timing"][q]["n"]
    for n, p in procs.items():
        if isinstance(p, dict) and "pid" in p and n != "launcher":
            assert not psutil.pid_exists(p["pid"]) or \
                psutil.Process(p["pid"]).status() == psutil.STATUS_ZOMBIE, n
    # the restarted recorder closed its log properly: a summary section, readable
    r1 = robot.d / "run.r1.mcap"
    assert r1.exists()
    from mcap.reader import make_reader

    with r1.open("rb") as f:
        assert make_reader(f).get_summary() is not None
    # in real time neither the camera (25 Hz) nor comm takes a per-period stream
    for name in ("camera", "comm"):
        subs = json.loads((robot.run / f"{name}.stats.json").read_text())["subscriptions"]
        assert "telemetry" in subs and not {"sim/truth", "sensor/frame",
                                            "actuator/command"} & set(subs), (name, subs)
    msgs = _read(robot.d / "run.mcap")
    assert any(m.dropout for t, m, _ in msgs if t == "sensor/frame")
    assert any(not m.camera_ok for t, m, _ in msgs if t == "sensor/frame")
    assert any(m.safety for t, m, _ in msgs if t == "sensor/frame")
    topics = {t for t, _, _ in msgs}
    assert {"supervisor/command", "supervisor/reply", "actuator/command",
            "sensor/frame"} <= topics
