"""The live system's own laws (manual drive, safe-stop) and the mode machine, in process."""

import math

import numpy as np
import pytest

from gyrover.scenario import load_scenario
from gyrover.system import messages as M
from gyrover.system.config import RunConfig
from gyrover.system.controller import LawRunner, ModeMachine
from gyrover.system.hardware import SimulatedRobot
from gyrover.system.laws import MANUAL


def _drive(v, w, realism, seconds=10.0):
    sc = load_scenario("balance", "improved", overrides={"realism": realism})
    hw = SimulatedRobot.from_scenario(sc, engine="numba")
    lr = LawRunner(MANUAL, sc.params.as_array(), MANUAL.gain_vector(), np.array([v, w]),
                   "numba")
    rows = []
    for k in range(int(seconds / hw.control_period)):
        t = k * hw.control_period
        r = hw.sample(k, t)
        hw.actuate(t, "velocity", lr.step(t, r.estimate))
        rows.append(hw.truth())
        assert hw.advance(t), f"fell at {t}"
    return np.array(rows), sc.params


@pytest.mark.parametrize("realism", ["ideal", "paper"])
@pytest.mark.parametrize("v,w", [(0.4, 0.5), (0.4, 0.0)])
def test_manual_drive_turns_at_the_commanded_rate(realism, v, w):
    # closed form: a steady turn at (alpha_dot, gamma_dot) = (w, v / R); the integral on
    # the turning rate removes the tilt-sensor bias's turn (realism=paper)
    s, p = _drive(v, w, realism)
    tail = s[len(s) * 6 // 10:]
    assert abs(tail[:, 5].mean() - w) < 0.05
    assert abs(tail[:, 7].mean() * p.R - v) < 1e-3


def _machine(mode="balance", **kw):
    cfg = RunConfig(mode=mode, run_dir="/tmp", sock_dir="/tmp", **kw)
    from gyrover.system.config import scenario_of

    return ModeMachine(cfg, scenario_of(cfg))


def _frame(k=0, t=0.0, **kw):
    st = dict(zip(M.STATE_FIELDS, [0, 0, 0, math.pi / 2, 0, 0, 0, 8.0], strict=True))
    st.update(kw)
    return M.SensorFrame(k=k, t=t, **st)


@pytest.mark.parametrize("cmd,err", [
    (M.Mode(mode="fly"), "unknown mode"),
    (M.Mode(mode="position"), "goal"),
    (M.Mode(mode="position", goal=[math.inf, 0.0]), "finite"),
    (M.Mode(mode="line", line=[0, 0, 0, 0]), "differ"),
    (M.Mode(mode="route", waypoints=[[0, 0]]), "waypoints"),
    (M.Mode(mode="balance", controller="magic"), "unknown controller"),
    (M.Joystick(speed=5.0, turn_rate=0.0), "out of range"),
    (M.Joystick(speed=0.1, turn_rate=math.nan), "out of range"),
    (M.ParamsSet(values={"kp": 0.0}), "kp"),
    (M.ParamsSet(values={"zz": 1.0}), "unknown parameter"),
])
def test_bad_commands_rejected_and_nothing_changes(cmd, err):
    mm = _machine()
    before = (mm.mode, mm.params.get(mm.key))
    r = mm.submit(cmd)
    assert not r.ok and err in r.error
    mm.step(_frame(), M.now_ns())
    assert (mm.mode, mm.params.get(mm.key)) == before
    assert mm.counters["rejected"] == 1


def test_changes_apply_at_the_next_period_boundary():
    mm = _machine()
    assert mm.submit(M.ParamsSet(values={"kp": 50.0})).ok
    assert mm.params.get(mm.key)["kp"] == 40.0  # not yet
    assert mm.submit(M.Mode(mode="position", goal=[1.0, 2.0])).ok
    assert mm.mode == "balance"
    kind, _ = mm.step(_frame(), M.now_ns())
    assert mm.mode == "position" and kind == "velocity"
    assert mm.params.get("balance/improved")["kp"] == 50.0


def test_parameters_of_a_law_left_in_the_same_period_do_not_wedge_the_machine():
    # issue 26, defect 1: Mode(position) then ParamsSet({'kp': 41}) (valid for the law
    # in force, balance/improved) in one period; before, the set was validated again
    # against the position law at the boundary, raised, and stayed queued: every later
    # step raised and idle was never applied
    mm = _machine()
    assert mm.submit(M.Mode(mode="position", goal=[1.0, 2.0])).ok
    assert mm.submit(M.ParamsSet(values={"kp": 41.0})).ok
    mm.step(_frame(), M.now_ns())
    assert mm.mode == "position" and not mm.pending
    assert mm.params.get("balance/improved")["kp"] == 41.0  # the law it was meant for
    assert mm.submit(M.Mode(mode="idle")).ok
    mm.step(_frame(1, 0.001), M.now_ns())
    assert mm.mode == "idle"


def test_a_joystick_after_idle_in_the_same_period_does_not_reenter_manual():
    # issue 26, defect 1: [idle, joystick] in one period re-entered manual
    mm = _machine()
    assert mm.submit(M.Mode(mode="idle")).ok
    assert mm.submit(M.Joystick(speed=0.3, turn_rate=0.2)).ok  # valid while balancing
    kind, _ = mm.step(_frame(), M.now_ns())
    assert mm.mode == "idle" and kind == "off"
    assert mm.counters["dropped"] == 1 and mm.events[-1][0] == "command_dropped"
    assert not mm.pending


def test_parameter_requests_in_idle_answer_at_once():
    # issue 26, defect 8: in idle no law runs; get and describe raised in the controller,
    # no reply was sent, and the requester timed out after 2 s
    mm = _machine()
    assert mm.submit(M.Mode(mode="idle")).ok
    mm.step(_frame(), M.now_ns())
    assert mm.mode == "idle"
    for req in (M.ParamsGet(), M.ParamsDescribe()):
        r = mm.submit(req)
        assert r.ok and r.data["law"] == "" and r.data.get("values", {}) == {}
    r = mm.submit(M.ParamsSet(values={"kp": 41.0}))
    assert not r.ok and "mode idle" in r.error


def test_link_loss_and_deadman_fall_back_to_balance():
    mm = _machine(link_timeout=0.05)
    assert mm.submit(M.Joystick(speed=0.3, turn_rate=0.2)).ok
    mm.step(_frame(), M.now_ns())
    assert mm.mode == "manual"
    mm.step(_frame(1, 0.001), M.now_ns() + 10**8)  # 0.1 s without the operator
    assert mm.mode == "balance" and mm.counters["link_lost"] == 1
    mm.submit(M.Joystick(speed=0.3, turn_rate=0.2))
    mm.step(_frame(2, 0.002), M.now_ns())
    assert mm.mode == "manual"
    mm.submit(M.Joystick(speed=0.0, turn_rate=0.0, deadman=False))
    mm.step(_frame(3, 0.003), M.now_ns())
    assert mm.mode == "balance"


def test_a_restarted_controller_resumes_mode_goal_and_gains():
    # issue 26, defect 3: a restarted controller came back in the start-up mode with the
    # start-up goal and gains
    import json

    mm = _machine()
    assert mm.submit(M.ParamsSet(values={"kp": 41.0})).ok  # balance/improved's gains
    mm.step(_frame(), M.now_ns())
    assert mm.submit(M.Mode(mode="position", goal=[1.0, 2.0])).ok
    mm.step(_frame(1, 0.001), M.now_ns())
    key = mm.key
    assert mm.submit(M.ParamsSet(values={"v_cruise": 0.7})).ok
    mm.step(_frame(2, 0.002), M.now_ns())
    snap = json.loads(json.dumps(mm.snapshot()))  # through the file's JSON
    fresh = _machine()  # what the launcher starts: the start-up mode, balance
    assert fresh.mode == "balance"
    fresh.restore(snap)
    assert fresh.mode == "position" and fresh.key == key
    np.testing.assert_array_equal(fresh.runner.ref, mm.runner.ref)
    assert fresh.params.get(key) == mm.params.get(key)
    np.testing.assert_array_equal(fresh.runner.g, mm.runner.g)
    assert fresh.params.get("balance/improved")["kp"] == 41.0
    assert fresh.events[-1][0] == "resumed"


def test_a_second_restart_keeps_the_gains_of_a_law_not_built_since_the_first():
    # restored gains of a law the restarted controller has not run yet wait as a preset;
    # its own snapshot must carry them, or a second restart loses them
    mm = _machine()
    assert mm.submit(M.ParamsSet(values={"kp": 41.0})).ok  # balance/improved
    mm.step(_frame(), M.now_ns())
    first = _machine(mode="position", goal=(3.0, 0.0))  # runs position/improved only
    first.restore({"mode": {"mode": "position", "goal": [3.0, 0.0]},
                   "params": mm.snapshot()["params"]})
    second = _machine(mode="position", goal=(3.0, 0.0))
    second.restore(first.snapshot())
    assert second.submit(M.Mode(mode="balance")).ok
    second.step(_frame(), M.now_ns())
    assert second.params.get("balance/improved")["kp"] == 41.0


def test_a_restarted_controller_does_not_resume_manual_drive():
    mm = _machine()
    assert mm.submit(M.Joystick(speed=0.3, turn_rate=0.2)).ok
    mm.step(_frame(), M.now_ns())
    assert mm.mode == "manual"
    fresh = _machine(mode="position", goal=(3.0, 0.0))
    fresh.restore(mm.snapshot())
    assert fresh.mode == "balance"  # no operator's sticks in a new process


def test_a_latched_estop_idles_the_controller_until_its_reset():
    # issue 26, defect 4: the sensor server latches the e-stop and lays the robot down;
    # the controller, told by the frames, goes idle and accepts no other mode until reset
    mm = _machine()
    mm.step(_frame(), M.now_ns())
    assert mm.mode == "balance"
    kind, _ = mm.step(_frame(1, 0.001, estop=True), M.now_ns())
    assert mm.mode == "idle" and kind == "off"
    assert any(k == "estop_seen" for k, _ in mm.events)
    r = mm.submit(M.Mode(mode="balance"))
    assert not r.ok and "e-stop is latched" in r.error
    mm.step(_frame(2, 0.002), M.now_ns())  # reset: the frames say so
    assert mm.submit(M.Mode(mode="balance")).ok


def test_heartbeats_do_not_keep_manual_mode():
    # issue 26, defect 2: any client's heartbeat fed the manual link watchdog, so the last
    # stick command held as long as any console tab (a watcher's too) was open
    mm = _machine(link_timeout=0.05)
    assert mm.submit(M.Joystick(speed=0.3, turn_rate=0.2)).ok
    mm.step(_frame(), M.now_ns())
    assert mm.mode == "manual"
    for _ in range(3):
        assert mm.submit(M.Heartbeat(station_ns=M.now_ns())).ok
    mm.step(_frame(1, 0.001), M.now_ns() + 10**8)  # 0.1 s without a stick command
    assert mm.mode == "balance" and mm.counters["link_lost"] == 1


def test_safe_stop_lays_it_down_as_an_ending():
    sc = load_scenario("balance", "improved", overrides={"realism": "paper"})
    mm = _machine(sets={"realism": "paper"}, engine="numba")
    hw = SimulatedRobot.from_scenario(sc, engine="numba")
    T = hw.control_period
    k = 0
    for k in range(12000):
        t = k * T
        if k == 300:
            assert mm.submit(M.Mode(mode="safe_stop")).ok
        r = hw.sample(k, t)
        f = M.SensorFrame(k=k, t=t, **dict(zip(M.STATE_FIELDS, map(float, r.estimate),
                                              strict=True)), down=hw.down)
        kind, u = mm.step(f, M.now_ns())
        hw.actuate(t, kind, u)
        if not hw.advance(t):
            break
    assert hw.down and mm.mode == "idle"
    assert 2.0 < k * T < 12.0  # slowly: the lean ramp takes its seconds
    assert any(e[0] == "safe_stop_done" for e in mm.events)


def test_balance_with_circle_stays_in_the_camera_field():
    # the disk cannot stand still: with --circle it circles at its floor speed
    cfg_sets = {"realism": "paper"}
    sc = load_scenario("balance", "improved", overrides=cfg_sets)
    mm = _machine(sets=cfg_sets, engine="numba", circle=1.5)
    hw = SimulatedRobot.from_scenario(sc, engine="numba")
    T = hw.control_period
    xy = []
    for k in range(40000):
        t = k * T
        r = hw.sample(k, t)
        f = M.SensorFrame(k=k, t=t, **dict(zip(M.STATE_FIELDS, map(float, r.estimate),
                                              strict=True)))
        kind, u = mm.step(f, M.now_ns())
        hw.actuate(t, kind, u)
        assert hw.advance(t), f"fell at {t}"
        xy.append(hw.truth()[:2])
    xy = np.array(xy)[15000:]
    c = xy.mean(axis=0)
    rad = np.hypot(*(xy - c).T)
    assert abs(rad.mean() - 1.5) < 0.3
    assert xy[:, 0].min() > -2 and xy[:, 0].max() < 6 and xy[:, 1].min() > -1 \
        and xy[:, 1].max() < 5  # the 8 m x 6 m field of the camera (realism defaults)


def test_the_mode_it_is_in_keeps_the_law_running():
    """A command for the mode, law and reference already running changes nothing: the
    law keeps its memory (a new start would take the improved balance law's wheel-rate
    floor as 0.3 of the present rate, cutting its authority at each repeat). Another
    reference or another law starts afresh."""
    mm = _machine()
    mm.step(_frame(), M.now_ns())
    runner = mm.runner
    assert mm.submit(M.Mode(mode="balance")).ok
    mm.step(_frame(1, 0.005), M.now_ns())
    assert mm.runner is runner and mm.events[-1][1]["kept"] is True
    mm.submit(M.Mode(mode="balance", controller="paper"))
    mm.step(_frame(2, 0.010), M.now_ns())
    assert mm.runner is not runner and mm.key == "balance/paper"
    for goal in ([1.0, 2.0], [1.0, 2.0], [3.0, 2.0]):
        mm.submit(M.Mode(mode="position", goal=goal))
        before = mm.runner
        mm.step(_frame(3, 0.015), M.now_ns())
        assert (mm.runner is before) == (goal == [1.0, 2.0] and before.c.task == "position")
