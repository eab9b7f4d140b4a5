"""The console's stand-in live robot, stepped directly (no thread, no clock), and its log."""

import csv
import math
import subprocess
import sys
import time

import pytest
from console_proc import log_msgs
from mcap.reader import make_reader

from gyrover.sim import COLUMNS
from gyrover.system import messages as M
from gyrover.system.console.commands import CommandError, parse_command
from gyrover.system.console.livesim import SPEED_MAX, TURN_RATE_MAX, LiveSim


@pytest.fixture
def sim(tmp_path):
    s = LiveSim(tmp_path / "run")
    yield s
    s.close()


def steps(s, n, until=None):
    for i in range(n):
        s._step()
        if until is not None and until(s):
            return i + 1
    return n


def cmd(s, **c):
    return s.submit(parse_command(c))


def test_balance_keeps_rolling_upright(sim):
    steps(sim, 250)  # 5 s
    m = sim.latest()
    assert m["ended"] is None and m["mode"] == "balance"
    assert abs(m["beta"] - math.pi / 2) < 0.01  # improved balance law settles the lean
    assert math.hypot(m["x"], m["y"]) > 0.5  # the disk cannot stand still (floor rate)


def test_goto_reaches_the_goal_then_balances(sim):
    cmd(sim, type="goto", x=2.0, y=2.0)
    n = steps(sim, 1500, until=lambda s: s.mode != "goto")
    m = sim.latest()
    assert sim.mode == "balance" and sim.ended is None, (n, m)
    assert math.hypot(sim._s[0] - 2.0, sim._s[1] - 2.0) <= 0.05


def test_manual_drive_turns_and_moves_and_deadman_falls_back(sim):
    steps(sim, 50)
    a0, x0, y0 = (float(sim._s[i]) for i in range(3))
    for i in range(150):
        if i % 5 == 0:
            cmd(sim, type="drive", speed=0.6, turn=0.5)
        sim._step()
    assert sim.mode == "manual"
    assert abs(float(sim._s[2]) - a0) > 0.3  # heading changed
    assert math.hypot(float(sim._s[0]) - x0, float(sim._s[1]) - y0) > 0.5
    cmd(sim, type="drive", speed=0.0, turn=0.0)  # let go
    assert sim.mode == "balance"
    cmd(sim, type="drive", speed=0.5, turn=0.0)
    assert sim.mode == "manual"
    time.sleep(sim.deadman + 0.1)  # no drive message for longer than the dead-man time
    sim._step()
    assert sim.mode == "balance" and sim.stats["deadman"] == 1


def test_bad_params_change_nothing_good_ones_apply(sim):
    before = sim.describe_params()
    for values in ({"kp": -1.0}, {"kp": 50.0, "no_such_gain": 1.0}, {"lean_max": 10.0}):
        with pytest.raises(CommandError):
            cmd(sim, type="set", values=values)
        assert sim.describe_params() == before
    cmd(sim, type="set", values={"kp": 50.0})
    assert sim.describe_params()["balance"]["kp"]["value"] == 50.0
    assert sim._g[0] == 50.0  # the running balance law uses it


def test_estop_refuses_commands_until_reset(sim):
    cmd(sim, type="estop")
    steps(sim, 5)
    assert sim.mode == "estop" and sim.latest()["u1"] == 0.0 and sim.latest()["u2"] == 0.0
    with pytest.raises(CommandError, match="reset"):
        cmd(sim, type="goto", x=1, y=1)
    cmd(sim, type="reset")
    assert sim.mode == "balance"


def test_safe_stop_ends_on_its_side_not_a_fall(sim):
    steps(sim, 25)
    cmd(sim, type="safe_stop")
    steps(sim, 1000, until=lambda s: s.ended is not None)
    assert sim.ended == "safe_stop"


def test_line_preset_runs_the_paper_experiment(sim):
    cmd(sim, type="preset", name="line")
    steps(sim, 2000, until=lambda s: s.mode != "line")
    assert sim.mode == "balance" and sim.ended is None
    assert abs(float(sim._s[0]) - 5.0) < 0.06 and abs(float(sim._s[1])) < 0.06


def test_log_records_commands_and_response_and_gyrover_log_exports_it(tmp_path):
    s = LiveSim(tmp_path / "run")
    for i in range(60):
        if i % 5 == 0:
            cmd(s, type="drive", speed=0.8, turn=0.2)
        s._step()
    with pytest.raises(CommandError):
        cmd(s, type="line", x1=1, y1=1, x2=1, y2=1)
    s.close()
    log = tmp_path / "run" / "log.mcap"
    with open(log, "rb") as f:  # a closed log has its summary: any MCAP reader reads it
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert {"/sim/truth", "/supervisor/command", "/supervisor/reply", "/event", "/status",
            "/tf"} <= topics
    drives = [m for m in log_msgs(log, "supervisor/command") if isinstance(m, M.Joystick)]
    assert len(drives) == 12
    assert drives[0].speed == pytest.approx(0.8 * SPEED_MAX) and drives[0].deadman
    assert drives[0].turn_rate == pytest.approx(0.2 * TURN_RATE_MAX)
    truth = log_msgs(log, "sim/truth")
    assert len(truth) == 60 and truth[-1].kind == "velocity"  # the manual law's plant
    rejected = [m for m in log_msgs(log, "supervisor/reply") if not m.ok]
    assert len(rejected) == 1 and "differ" in rejected[0].error
    out = tmp_path / "csv"
    r = subprocess.run([sys.executable, "-m", "gyrover", "log", "export", str(log), "--out",
                        str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    traj = (out / "trajectory.csv").read_text().splitlines()
    assert traj[0] == ",".join(COLUMNS) and len(traj) == 61
    rows = list(csv.DictReader((out / "supervisor_command.csv").open()))
    assert sum(1 for row in rows if row["type"] == "joystick") == 12


def test_a_truncated_log_reads_back_up_to_its_last_chunk(tmp_path):
    s = LiveSim(tmp_path / "run")
    for _ in range(6):
        steps(s, 50)
        time.sleep(0.11)  # a chunk per 100 ms
    s.close()
    data = (tmp_path / "run" / "log.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])  # as if the process were killed
    n = len(log_msgs(cut, "sim/truth"))
    assert 50 <= n < 300


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_balance_is_the_offline_engine_run_bit_for_bit(tmp_path, engine):
    # the stand-in steps the engine's own stages in the rollout's order: the telemetry
    # is the offline simulator's trajectory, every bit, for either engine
    import numpy as np

    from gyrover.control import get_controller
    from gyrover.sim import simulate

    s = LiveSim(tmp_path / "run", engine=engine)
    try:
        s0 = s._s.copy()
        rows = []
        for _ in range(100):
            s._step()
            m = s.latest()
            rows.append([m[c] for c in COLUMNS])
    finally:
        s.close()
    c = get_controller("balance", "improved")
    off = simulate(c, s0, plant_params=s.params, duration=100 * s.Tc, control_period=s.Tc,
                   max_step=0.005, record_period=s.Tc, engine=engine)
    assert np.array_equal(np.array(rows), off.data[:100])
