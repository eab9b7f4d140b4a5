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
        self.http = httpx.Client(base_url=self.url, timeout=10.0,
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
    codes = [flood.post("/api/command", content=b"x").json()["error"] for _ in range(300)]
    assert any("rate limit" in e for e in codes)
    assert robot.status()["counters"]["rate_limited"] > c0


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
    # short: after a long gap (0.3 s) the estimator's first update extrapolates over the
    # whole gap and the robot falls (docs/system.md)
    r = robot.send(type="fault", name="sensor_dropout", duration=0.05)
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
    msgs = _read(robot.d / "run.mcap")
    assert any(m.dropout for t, m, _ in msgs if t == "sensor/frame")
    assert any(not m.camera_ok for t, m, _ in msgs if t == "sensor/frame")
    assert any(m.safety for t, m, _ in msgs if t == "sensor/frame")
    topics = {t for t, _, _ in msgs}
    assert {"supervisor/command", "supervisor/reply", "actuator/command",
            "sensor/frame"} <= topics
