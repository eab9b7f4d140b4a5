"""The console's stand-in live robot, stepped directly (no thread, no clock), and its log."""

import math
import time

import pytest
from mcap.reader import make_reader

from gyrover.sim import COLUMNS
from gyrover.system.console.commands import CommandError, parse_command
from gyrover.system.console.flightlog import LogError, export_csv, read_messages
from gyrover.system.console.livesim import LiveSim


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
    assert math.hypot(sim._s[0, 0] - 2.0, sim._s[1, 0] - 2.0) <= 0.05


def test_manual_drive_turns_and_moves_and_deadman_falls_back(sim):
    steps(sim, 50)
    a0, x0, y0 = (float(sim._s[i, 0]) for i in range(3))
    for i in range(150):
        if i % 5 == 0:
            cmd(sim, type="drive", speed=0.6, turn=0.5)
        sim._step()
    assert sim.mode == "manual"
    assert abs(float(sim._s[2, 0]) - a0) > 0.3  # heading changed
    assert math.hypot(float(sim._s[0, 0]) - x0, float(sim._s[1, 0]) - y0) > 0.5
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
    assert sim._g[0, 0] == 50.0  # the running balance law uses it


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
    assert abs(float(sim._s[0, 0]) - 5.0) < 0.06 and abs(float(sim._s[1, 0])) < 0.06


def test_log_records_commands_and_response_and_exports_csv(tmp_path):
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
    assert {"/state", "/operator/drive", "/command", "/event"} <= topics
    drives = [m for _t, m in read_messages(log, ["/operator/drive"])]
    assert len(drives) == 12 and drives[0]["speed"] == 0.8
    states = [m for _t, m in read_messages(log, ["/state"])]
    assert len(states) == 60 and states[-1]["mode"] == "manual"
    rejected = [m for _t, m in read_messages(log, ["/command"]) if not m["ok"]]
    assert len(rejected) == 1 and "differ" in rejected[0]["error"]
    files = export_csv(log, tmp_path / "csv")
    traj = (tmp_path / "csv" / "trajectory.csv").read_text().splitlines()
    assert traj[0] == ",".join(COLUMNS) and len(traj) == 61
    assert {p.name for p in files} >= {"trajectory.csv", "state.csv", "operator_drive.csv"}


def test_a_truncated_log_reads_back_up_to_its_last_chunk(tmp_path):
    s = LiveSim(tmp_path / "run")
    steps(s, 400)
    s.close()
    data = (tmp_path / "run" / "log.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])  # as if the writer were killed
    n = sum(1 for _ in read_messages(cut, ["/state"]))
    assert 100 < n < 400
    bad = tmp_path / "bad.mcap"
    bad.write_text("not a log")
    with pytest.raises(LogError):
        list(read_messages(bad))
