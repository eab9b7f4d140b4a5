"""gyrover robot --clock sim, as a user runs it: separate processes, the offline run bit for
bit, the flight log read back, exported and replayed, and no process left behind."""

import json
import os
import subprocess
import sys

import numpy as np
import psutil
import pytest

from gyrover.scenario import load_scenario
from gyrover.sim import simulate
from gyrover.system.export import trajectory
from gyrover.system.recorder import read_log

pytestmark = pytest.mark.timeout(240)
GYROVER = [sys.executable, "-m", "gyrover"]
SETS = ["--set", "realism=paper", "--seed", "3"]


def _cli(*args, timeout=200):
    return subprocess.run([*GYROVER, *args], capture_output=True, text=True, timeout=timeout)


class _Done:
    def __init__(self, rc, out, err):
        self.returncode, self.stdout, self.stderr = rc, out, err


def _main(capsys, *args):
    # the CLI in process (what `gyrover ...` runs), for commands that start no programs
    from gyrover.cli import main

    capsys.readouterr()
    rc = main(list(args))
    cap = capsys.readouterr()
    return _Done(rc, cap.out, cap.err)


@pytest.fixture(scope="module")
def lockstep(tmp_path_factory):
    d = tmp_path_factory.mktemp("lockstep")
    r = _cli("robot", "--headless", "--clock", "sim", "--engine", "numpy", "--mode", "balance",
             "--duration", "0.3", "--log", str(d / "run.mcap"), "--run-dir", str(d / "run"),
             "--json", *SETS)
    assert r.returncode == 0, r.stderr
    return d, json.loads(r.stdout)


def test_lockstep_log_equals_offline_simulator_bit_for_bit(lockstep):
    d, summary = lockstep
    assert summary["ended"] == "duration" and summary["fell"] is False
    live = trajectory(list(read_log(d / "run.mcap")))
    sc = load_scenario("balance", "improved", overrides={"realism": "paper", "seed": 3,
                                                         "duration": 0.3})
    s = sc.sim
    off = simulate(sc.controller, sc.s0, plant_params=sc.params, gains=sc.gains, ref=sc.ref,
                   duration=0.3, control_period=s.control_period, max_step=s.max_step,
                   beta_min=s.beta_min, record_period=s.control_period, robot=sc.robot,
                   hw_params=sc.robot.hp, seed=3, engine="numpy")
    assert live.shape == off.data.shape == (301, 11)
    assert np.array_equal(live, off.data)


def test_lockstep_with_the_numba_engine_is_the_same_run(lockstep, tmp_path):
    # --engine numba: the programs call the engine's compiled stages; the log is the
    # same run, every bit, as the numpy programs' (and so as the offline simulator's)
    d, _ = lockstep
    r = _cli("robot", "--headless", "--clock", "sim", "--engine", "numba", "--mode", "balance",
             "--duration", "0.3", "--log", str(tmp_path / "run.mcap"), "--run-dir",
             str(tmp_path / "run"), "--json", *SETS)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["ended"] == "duration"
    fast = trajectory(list(read_log(tmp_path / "run.mcap")))
    ref = trajectory(list(read_log(d / "run.mcap")))
    assert fast.shape == ref.shape == (301, 11)
    assert np.array_equal(fast, ref)


def test_processes_json_and_no_orphans(lockstep):
    d, summary = lockstep
    procs = json.loads((d / "run" / "processes.json").read_text())
    names = {"sensor", "controller", "camera", "comm", "recorder"}
    assert names <= set(procs)
    for n in names:
        assert not psutil.pid_exists(procs[n]["pid"]) or \
            psutil.Process(procs[n]["pid"]).status() == psutil.STATUS_ZOMBIE
    assert all(v == 0 for v in summary["restarts"].values())
    assert summary["counters"]["missed_commands"] == 0


def test_log_info_export_replay(lockstep, tmp_path, capsys):
    d, _ = lockstep
    r = _main(capsys, "log", "info", str(d / "run.mcap"), "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    for topic in ("sensor/frame", "actuator/command", "sim/truth", "tf", "event"):
        assert info["topics"].get(topic, 0) > 0, topic
    assert info["topics"]["sensor/frame"] == 300
    r = _main(capsys, "log", "export", str(d / "run.mcap"), "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    tr = np.loadtxt(tmp_path / "trajectory.csv", delimiter=",", skiprows=1)
    assert np.array_equal(tr, trajectory(list(read_log(d / "run.mcap"))))
    head = (tmp_path / "trajectory.csv").read_text().splitlines()[0]
    assert head == "t,x,y,alpha,beta,gamma,alpha_dot,beta_dot,gamma_dot,u1,u2"
    assert (tmp_path / "sensor_frame.csv").exists()
    r = _main(capsys, "log", "replay", str(d / "run.mcap"), "--json")
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["frames"] == 300 and rep["identical"] == 300


def test_log_info_and_replay_print_a_table_without_json(lockstep, capsys):
    d, _ = lockstep
    for cmd, needle in (("info", "sensor/frame=300"), ("replay", "identical")):
        r = _main(capsys, "log", cmd, str(d / "run.mcap"))
        assert r.returncode == 0, r.stderr
        assert needle in r.stdout and not r.stdout.lstrip().startswith("{")


def test_the_config_with_the_token_is_private(lockstep):
    d, _ = lockstep
    assert (d / "run" / "config.json").stat().st_mode & 0o777 == 0o600


def test_a_run_without_run_dir_leaves_nothing_behind(tmp_path):
    # the temporary run folder holds config.json, with the token: removed after the run
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    r = subprocess.run([*GYROVER, "robot", "--headless", "--duration", "0.1", "--json"],
                       capture_output=True, text=True, timeout=200, env=env)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["ended"] == "duration"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args,msg", [
    (["robot", "--set", "bogus=1"], "unknown key"),
    (["robot", "--set", "beta0=nan"], "finite"),
    (["robot", "--goal", "1,2"], "--goal goes with"),
    (["robot", "--mode", "position", "--goal", "1,x"], "--goal"),
    (["robot", "--mode", "line", "--line", "1,1,1,1"], "P1 and P2"),
    # issue 26, defect 7: a short token crash-looped the communication server
    (["robot", "--token", "short"], "at least 16 characters"),
    (["robot", "--headless", "--open"], "exclude each other"),
    (["robot", "--hardware", "python:no_such_module:Driver"], "no_such_module"),
    (["robot", "--hardware", "serial"], "hardware"),
    (["robot", "--hardware", "python:gyrover.params:Params"], "not a Hardware driver"),
    (["log", "info", "/nonexistent.mcap"], "cannot read"),
])
# (the CLI in process: these fail before any program starts, so no process is needed)
def test_bad_input_exit_2_one_line(args, msg, capsys):
    r = _main(capsys, *args)
    assert r.returncode == 2
    assert msg in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr


def test_log_info_on_garbage_file(tmp_path, capsys):
    p = tmp_path / "x.mcap"
    p.write_bytes(os.urandom(300))
    r = _main(capsys, "log", "info", str(p))
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_launcher_killed_leaves_no_orphans(tmp_path):
    # PR_SET_PDEATHSIG: a launcher killed -9 takes its programs with it
    import signal
    import time

    run = tmp_path / "run"
    p = subprocess.Popen([*GYROVER, "robot", "--headless", "--clock", "sim", "--duration", "60",
                          "--run-dir", str(run)], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    try:
        t_end = time.monotonic() + 120
        while True:
            assert time.monotonic() < t_end and p.poll() is None
            f = run / "processes.json"
            # launcher, 4 programs (no log), sock_dir
            if f.exists() and len(json.loads(f.read_text())) >= 6:
                break
            time.sleep(0.2)
        pids = [v["pid"] for k, v in json.loads(f.read_text()).items()
                if isinstance(v, dict) and "pid" in v and k != "launcher"]
        assert all(psutil.pid_exists(q) for q in pids)
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()

    def alive(q):
        try:
            return psutil.Process(q).status() != psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return False

    t_end = time.monotonic() + 30
    while any(alive(q) for q in pids) and time.monotonic() < t_end:
        time.sleep(0.2)
    left = [q for q in pids if alive(q)]
    for q in left:
        os.kill(q, signal.SIGKILL)
    assert not left


def test_route_mode_without_a_log(tmp_path):
    # no --log: no recorder is started (it used to exit, be restarted, and stall the start)
    r = _cli("robot", "--headless", "--mode", "route", "--waypoints", "0,0 4,0 4,4",
             "--duration", "0.1", "--run-dir", str(tmp_path / "run"), "--json")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["ended"] == "duration" and s["t_end"] == pytest.approx(0.1)
    assert "recorder" not in s["exit_codes"] and all(v == 0 for v in s["restarts"].values())
    assert s["final_distance_to_goal"] > 0


def test_telemetry_is_the_run_at_50_hz_and_the_comm_server_takes_no_per_period_stream(
        lockstep):
    # the communication server gets the frame, truth and command as one telemetry message
    # at TELEMETRY_HZ (each per-period stream costs a receiver ~0.1 core at 1 kHz)
    from gyrover.system import messages as M
    from gyrover.system.bus import LOSSY

    d, _ = lockstep
    comm = json.loads((d / "run" / "comm.stats.json").read_text())
    assert "telemetry" in comm["subscriptions"]
    assert not set(comm["subscriptions"]) & (LOSSY - {"status", "telemetry"})
    msgs = list(read_log(d / "run.mcap"))
    truth = {m.k: m for _, m, _ in msgs if isinstance(m, M.Truth)}
    frames = {m.k: m for _, m, _ in msgs if isinstance(m, M.SensorFrame)}
    tele = [m for _, m, _ in msgs if isinstance(m, M.Telemetry)]
    every = round(1.0 / (M.TELEMETRY_HZ * 1e-3))  # 1 kHz control: every 20th period
    assert [m.k for m in tele] == list(range(0, 300, every))
    for m in tele:  # the very messages of the per-period streams, not copies that drift
        assert m.truth == truth[m.k] and m.frame == frames[m.k]


def test_the_real_time_pair_runs_first(lockstep):
    # sensor server and controller at nice -10 where priorities may be raised (root),
    # else at the default; the others yield to them
    d, _ = lockstep
    may_raise = os.geteuid() == 0
    for name, nice in (("sensor", -10 if may_raise else 0), ("controller", -10 if may_raise
                                                             else 0),
                       ("recorder", 5), ("camera", 3), ("comm", 3)):
        assert json.loads((d / "run" / f"{name}.stats.json").read_text())["nice"] == nice, name


def test_a_program_whose_beat_stops_is_hung_and_killed(tmp_path):
    # issue 26, defect 10: a hung (SIGSTOPped) program was never detected
    import time

    from gyrover.system.config import RunConfig
    from gyrover.system.launcher import HANG_S, Launcher
    from gyrover.system.runtime import beat_path

    L = Launcher(RunConfig(run_dir=str(tmp_path), sock_dir=str(tmp_path)))
    p = subprocess.Popen(["sleep", "60"])
    L.started_ns["controller"] = time.monotonic_ns() - int(10 * HANG_S * 1e9)

    def beat(age_s):
        with open(beat_path(str(tmp_path), "controller"), "wb") as f:
            f.write(int(time.monotonic_ns() - age_s * 1e9).to_bytes(8, "little"))

    try:
        assert not L._hung("controller", p)  # no beat yet: starting
        beat(0.1)
        assert not L._hung("controller", p) and p.poll() is None
        beat(HANG_S + 0.5)
        assert L._hung("controller", p) and p.returncode == -9
        assert L.events[-1]["kind"] == "hung_controller"
    finally:
        if p.poll() is None:
            p.kill()


def test_an_estop_from_a_watcher_under_a_flood_lays_the_robot_down(tmp_path):
    # issue 26, defect 4: the e-stop was an ordinary command (watchers could not send it,
    # a flood of heartbeats rate-limited it, it went through the controller, not latched)
    import time

    import httpx

    token = "estop-test-token-0123456789"
    run = tmp_path / "run"
    p = subprocess.Popen(
        [*GYROVER, "robot", "--headless", "--clock", "real", "--mode", "position", "--goal",
         "0,0", "--set", "x0=3", "--duration", "60", "--set", "control_period=0.005",
         "--token", token, "--run-dir", str(run), "--json"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        t_end = time.monotonic() + 120
        while not (run / "comm.json").exists():
            assert p.poll() is None and time.monotonic() < t_end, p.stderr.read()
            time.sleep(0.2)
        url = json.loads((run / "comm.json").read_text())["url"].rstrip("/")

        def client(name):
            return httpx.Client(base_url=url, timeout=10.0, headers={
                "Authorization": f"Bearer {token}", "X-Gyrover-Client": name})

        driver, watcher = client("driver"), client("watcher")
        while driver.get("/api/status").json()["frame"] is None:
            assert time.monotonic() < t_end
            time.sleep(0.2)
        seq = iter(range(1, 10_000))
        assert driver.post("/api/command", content=json.dumps(
            {"type": "mode", "mode": "position", "goal": [0, 0], "seq": next(seq)})).is_success
        r = watcher.post("/api/command", content=json.dumps(
            {"type": "mode", "mode": "balance", "seq": next(seq)}))
        assert r.status_code == 400 and "watching only" in r.text  # a watcher: no driving
        r = watcher.post("/api/command", content=json.dumps(
            {"type": "estop", "reset": True, "seq": next(seq)}))
        assert r.status_code == 400 and "watching only" in r.text  # the reset: the driver's
        from concurrent.futures import ThreadPoolExecutor

        flood = [json.dumps({"type": "heartbeat", "seq": next(seq)}) for _ in range(300)]
        with ThreadPoolExecutor(16) as ex:  # well over the 50 per second a client may send
            codes = list(ex.map(lambda m: watcher.post("/api/command", content=m).status_code,
                                flood))
        assert codes.count(400) > 50  # refused: rate limited (or out of order), counted below
        r = watcher.post("/api/command", content=json.dumps({"type": "estop", "seq": 1}))
        assert r.status_code == 200 and r.json()["data"]["estop"] == "latched"
        out, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err
    s = json.loads(out)
    assert s["ended"] == "estop" and s["fell"] is False  # laid down, not fallen
    assert s["counters"]["estop"] == 1 and s["comm_counters"]["estop"] == 1
    assert s["comm_counters"]["rate_limited"] > 20  # the flood was rate limited; not the e-stop
    assert s["t_end"] < 30  # it did not drive on to the goal or the end of the run


def test_a_driver_without_the_true_state_runs_the_robot_and_is_disarmed(tmp_path):
    # a real robot's driver returns no true state (truth() is None): the loop crashed on
    # it (hw.truth()[3]); the driver's life cycle: open, arm, then disarm and close
    from pathlib import Path

    calls = tmp_path / "calls.txt"
    env = {**os.environ, "GYROVER_TEST_DRIVER_LOG": str(calls),
           "PYTHONPATH": os.pathsep.join([str(Path(__file__).parent),
                                          os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run([*GYROVER, "robot", "--headless", "--clock", "sim", "--duration", "0.3",
                        "--hardware", "python:drivers:BlindRobot", "--log",
                        str(tmp_path / "run.mcap"), "--run-dir", str(tmp_path / "run"),
                        "--json"], capture_output=True, text=True, timeout=200, env=env)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["ended"] == "duration" and s["state_from"] == "estimate"
    assert s["hardware"] == "blind-simulated"
    assert calls.read_text().split() == ["open", "arm", "disarm", "close"]
    topics = {tp for tp, _, _ in read_log(tmp_path / "run.mcap")}
    assert "sensor/frame" in topics and "actuator/command" in topics
    assert "sim/truth" not in topics and "tf" not in topics


def test_rt_gives_the_real_time_pair_fifo_and_locked_memory_where_permitted(tmp_path):
    # --rt (issue 26): SCHED_FIFO and mlockall for the sensor server and the controller;
    # refused without the privilege, never fatal; the other programs unchanged
    run = tmp_path / "run"
    r = _cli("robot", "--headless", "--rt", "--duration", "0.5", "--run-dir", str(run), "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["ended"] == "duration"
    root = os.geteuid() == 0
    for name in ("sensor", "controller"):
        rt = json.loads((run / f"{name}.stats.json").read_text())["rt"]
        if root:
            assert rt == {"sched": "SCHED_FIFO 50", "mlockall": "locked"}, (name, rt)
        else:
            assert rt["sched"].startswith(("SCHED_FIFO", "refused")), (name, rt)
    assert json.loads((run / "comm.stats.json").read_text())["rt"] == {}


def test_the_launchers_event_list_is_bounded_and_the_run_end_always_heard(tmp_path):
    # a flood of events (rejections) grew the launcher's list without bound; bounded, it
    # must still hear the sensor server's run_end, or the run would wait for its timeout
    from gyrover.system import messages as M
    from gyrover.system.config import RunConfig
    from gyrover.system.launcher import MAX_EVENTS, Launcher

    L = Launcher(RunConfig(run_dir=str(tmp_path), sock_dir=str(tmp_path)))
    for _ in range(MAX_EVENTS + 50):
        L._on_event(M.Event(source="comm", kind="command_rejected"))
    assert len(L.events) == MAX_EVENTS and L.events_dropped == 50
    L._on_event(M.Event(source="sensor", kind="run_end", detail={"ended": "duration"}))
    assert L.ended.is_set() and L.end_summary == {"ended": "duration"}
