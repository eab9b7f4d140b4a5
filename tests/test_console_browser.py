"""The console in a real browser: Debian's Chromium, headless, driven by Playwright, against
the real ``gyrover console`` process on 127.0.0.1.

Without Chromium these tests fail (``make test`` installs it: scripts/system-deps). Set
``GYROVER_SCREENSHOTS=DIR`` to keep the screenshots they take.

One server, one browser and one driving page serve the module (the tests that need their
own context make it). The robot is a real-time process on a shared machine: under load its
loop falls behind real time and the page's 20 Hz drive repeats pause (the dead-man then
falls back to balance until the next one). So no test sleeps for a fixed time and expects
the robot to have moved: each waits, with a generous deadline, for the robot's own time,
its readouts or its log to show what it asserts.
"""

import math
import os
import shutil
import time
from pathlib import Path

import pytest
from chromium import ARGS, chromium_path
from console_proc import ConsoleProcess, log_msgs, wait_for

from gyrover import Params
from gyrover.sim import COLUMNS
from gyrover.system import messages as M
from gyrover.tasks import GOAL_TOLERANCE

#: deadlines: a page to load, the robot to do something (generous: a loaded machine)
LOAD_S, ROBOT_S = 60.0, 90.0


@pytest.fixture(scope="module")
def browser():
    exe = chromium_path()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=exe, args=ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    s = ConsoleProcess(tmp_path_factory.mktemp("runs"))
    yield s
    s.stop()


@pytest.fixture(scope="module")
def page(browser, server):
    # touch too: a touch screen's page takes mouse, pen and touch alike
    ctx = browser.new_context(viewport={"width": 1480, "height": 1000}, accept_downloads=True,
                              has_touch=True)
    pg = ctx.new_page()
    pg.errors = []
    pg.on("pageerror", lambda e: pg.errors.append(str(e)))
    pg.goto(server.url)
    wait_for(lambda: readout(pg, "role-readout") == "driver", timeout=LOAD_S)
    yield pg
    ctx.close()


@pytest.fixture(autouse=True)
def _checks(request, server, tmp_path):
    """After each test: the server is alive, the page threw nothing; screenshots kept."""
    yield
    server.alive()
    if "page" in request.fixturenames:
        pg = request.getfixturevalue("page")
        errors, pg.errors[:] = list(pg.errors), []
        assert errors == []
    shots = os.environ.get("GYROVER_SCREENSHOTS")
    if shots:
        for p in tmp_path.glob("*.png"):
            shutil.copy(p, Path(shots) / p.name)


def readout(pg, testid) -> str:
    return pg.get_by_test_id(testid).inner_text().strip()


def number(pg, testid) -> float:
    return float(readout(pg, testid))


def fresh(pg, server):
    """Back to a known start: reset, balance."""
    pg.get_by_test_id("reset").click()
    wait_for(lambda: readout(pg, "mode-readout") == "balance" and number(pg, "t-readout") < 2,
             timeout=ROBOT_S)


def robot_time_passes(pg, dt):
    """Wait until the robot's own clock (its t readout) has run ``dt`` seconds on."""
    t0 = number(pg, "t-readout")
    wait_for(lambda: number(pg, "t-readout") >= t0 + dt, timeout=ROBOT_S)


def logged(server, topic, pred, n=1):
    """Wait until the flight log holds ``n`` messages of ``topic`` that satisfy ``pred``
    (the log is written in 100 ms chunks by the robot's thread); those messages."""
    return wait_for(lambda: (lambda ms: ms if len(ms) >= n else None)(
        [m for m in log_msgs(server.log, topic) if pred(m)]), timeout=ROBOT_S)


def test_open_with_the_token_gets_an_httponly_session_and_live_plots(page, server, tmp_path):
    assert page.url == server.base + "/"  # the token left the address bar
    assert "gyrover_session" not in page.evaluate("document.cookie")  # HttpOnly
    cookies = page.context.cookies()
    assert any(c["name"] == "gyrover_session" and c["httpOnly"] for c in cookies)
    for tid in ("mode-balance", "mode-goto", "mode-line", "mode-route", "estop", "lean-readout",
                "wheel-rate-readout", "joystick-left", "joystick-right", "download-log", "map"):
        assert page.get_by_test_id(tid).is_visible(), tid
    # frames are drawn (the >= 20 frames/s target is measured in benchmarks/console_fps.py)
    wait_for(lambda: readout(page, "fps-readout") not in ("-", "0"), timeout=LOAD_S)
    robot_time_passes(page, 0.2)  # telemetry is live
    page.screenshot(path=tmp_path / "console-open.png")


def test_drive_with_a_joystick_changes_heading_and_position_in_readouts_and_log(page, server,
                                                                             tmp_path):
    fresh(page, server)
    page.get_by_test_id("mode-balance").click()
    wait_for(lambda: readout(page, "mode-readout") == "balance")
    a0, x0, y0 = (number(page, t) for t in ("heading-readout", "x-readout", "y-readout"))
    box = page.get_by_test_id("joystick-left").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    ns_start = time.monotonic_ns()  # one clock for every process on the machine
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx, cy - 55, steps=6)  # push the speed stick forward
    wait_for(lambda: readout(page, "mode-readout") == "manual", timeout=ROBOT_S)
    robot_time_passes(page, 2.0)
    page.keyboard.down("KeyA")  # and turn left from the keyboard while the stick drives

    def moved():
        a, x, y = (number(page, t) for t in ("heading-readout", "x-readout", "y-readout"))
        return a - a0 > 0.5 and math.hypot(x - x0, y - y0) > 1.0  # turned left, and drove

    wait_for(moved, timeout=ROBOT_S)
    page.screenshot(path=tmp_path / "console-drive.png")
    page.mouse.up()
    page.keyboard.up("KeyA")
    wait_for(lambda: readout(page, "mode-readout") == "balance", timeout=ROBOT_S)  # let go
    # the let-go is in the log (its chunk written) before the log is downloaded
    logged(server, "supervisor/command", lambda m: isinstance(m, M.Joystick)
           and m.mono_ns > ns_start and not m.deadman and m.speed == 0.0)
    ns_end = time.monotonic_ns()
    # the log holds the joystick commands and the robot's response to them
    with page.expect_download() as dl:
        page.get_by_test_id("download-log").click()
    log = tmp_path / "log.mcap"
    dl.value.save_as(log)
    drives = [m for m in log_msgs(log, "supervisor/command")
              if isinstance(m, M.Joystick) and ns_start <= m.mono_ns <= ns_end]
    assert len(drives) >= 40  # the page repeats a held stick at 20 Hz
    assert max(m.speed for m in drives) > 0.5 and max(m.turn_rate for m in drives) > 0.5
    assert not drives[-1].deadman and drives[-1].speed == 0.0  # the let-go
    held = [m.mono_ns for m in drives if m.deadman]
    truth = [m for m in log_msgs(log, "sim/truth") if held[0] <= m.mono_ns <= held[-1]]
    assert len(truth) > 100  # the robot's response while the stick was held
    assert truth[-1].alpha - truth[0].alpha > 0.5
    assert math.hypot(truth[-1].x - truth[0].x, truth[-1].y - truth[0].y) > 1.0


def test_click_a_goal_on_the_map_and_see_it_reached(page, server, tmp_path):
    fresh(page, server)
    page.get_by_test_id("mode-goto").click()
    box = page.get_by_test_id("map").bounding_box()
    page.mouse.click(box["x"] + box["width"] * 0.8, box["y"] + box["height"] * 0.25)
    wait_for(lambda: readout(page, "mode-readout") == "goto", timeout=ROBOT_S)
    gx, gy = (float(v) for v in readout(page, "goal-readout").split(","))
    x0, y0 = number(page, "x-readout"), number(page, "y-readout")
    assert math.hypot(gx - x0, gy - y0) > 1.0  # a goal worth driving to
    page.screenshot(path=tmp_path / "console-goto.png")
    ns = time.monotonic_ns()  # CLOCK_MONOTONIC: one clock for every process on the machine
    wait_for(lambda: readout(page, "mode-readout") == "balance", timeout=ROBOT_S)  # reached
    hit = logged(server, "event", lambda m: m.kind == "goal_reached" and m.mono_ns > ns)[-1]
    # the last true state published before the robot time of the event: within the goal
    # tolerance plus the way rolled since (Truth is published at its own rate; a robot
    # behind real time under load steps several periods between two)
    at = [m for m in log_msgs(server.log, "sim/truth") if m.t <= hit.t][-1]
    rolled = Params().R * abs(at.gamma_dot) * (hit.t - at.t)
    # the goal as the robot has it (the readout shows it rounded to 1 cm)
    goal = [m.goal for m in log_msgs(server.log, "status") if m.goal and m.t <= hit.t][-1]
    assert math.hypot(goal[0] - gx, goal[1] - gy) <= 0.005 * math.sqrt(2) + 1e-12
    assert math.hypot(at.x - goal[0], at.y - goal[1]) <= GOAL_TOLERANCE + 1.1 * rolled + 1e-9


def test_estop_stops_the_motors_and_refuses_commands_until_reset(page, server):
    fresh(page, server)
    ns0 = time.monotonic_ns()
    page.get_by_test_id("estop").click()
    wait_for(lambda: readout(page, "mode-readout") == "estop", timeout=ROBOT_S)
    page.get_by_test_id("mode-balance").click()
    wait_for(lambda: "reset" in readout(page, "status-message"), timeout=ROBOT_S)
    assert readout(page, "mode-readout") == "estop"
    ns = logged(server, "supervisor/command", lambda m: isinstance(m, M.Mode)
                and m.mode == "idle" and m.mono_ns > ns0)[-1].mono_ns  # the e-stop: motors off
    after = logged(server, "sim/truth", lambda m: m.mono_ns > ns, n=10)
    assert all(m.u1 == 0.0 and m.u2 == 0.0 for m in after)
    page.get_by_test_id("reset").click()
    wait_for(lambda: readout(page, "mode-readout") == "balance", timeout=ROBOT_S)


def test_a_hidden_tab_lets_go_of_the_drive(page, server):
    fresh(page, server)
    page.keyboard.down("KeyW")
    wait_for(lambda: readout(page, "mode-readout") == "manual", timeout=ROBOT_S)
    # as the browser does when the tab goes to the background
    page.evaluate("""Object.defineProperty(document, 'hidden', {value: true, configurable: true});
                     document.dispatchEvent(new Event('visibilitychange'))""")
    wait_for(lambda: readout(page, "mode-readout") == "balance", timeout=ROBOT_S)
    page.keyboard.up("KeyW")
    page.evaluate("""delete document.hidden;
                     document.dispatchEvent(new Event('visibilitychange'))""")


def test_bad_gains_get_a_message_and_change_nothing(page, server):
    before = page.context.request.get(server.base + "/api/params").json()
    field = page.get_by_test_id("param-balance-kp")
    for bad, words in (("abc", "finite"), ("-1", "kp")):
        field.fill(bad)
        page.get_by_test_id("params-apply").click()
        wait_for(lambda w=words: w in readout(page, "params-message"), timeout=ROBOT_S)
        assert page.context.request.get(server.base + "/api/params").json() == before
    field.fill("45")
    page.get_by_test_id("params-apply").click()
    wait_for(lambda: readout(page, "params-message") == "applied", timeout=ROBOT_S)
    now = page.context.request.get(server.base + "/api/params").json()
    assert now["balance"]["kp"]["value"] == 45.0
    page.get_by_test_id("param-balance-kp").fill(str(before["balance"]["kp"]["value"]))
    page.get_by_test_id("params-apply").click()
    wait_for(lambda: readout(page, "params-message") == "applied", timeout=ROBOT_S)


def test_presets_and_downloads(page, server, tmp_path):
    ns = time.monotonic_ns()
    page.get_by_test_id("preset-position").click()  # Sec. 7.2: (3, 4) -> (0, 0)
    wait_for(lambda: readout(page, "mode-readout") == "goto", timeout=ROBOT_S)
    assert readout(page, "goal-readout") == "0.00, 0.00"
    start = logged(server, "event", lambda m: m.kind == "console_command" and m.mono_ns > ns)[-1]
    first = logged(server, "sim/truth", lambda m: m.mono_ns > start.mono_ns)[0]
    assert (first.x, first.y) == (3.0, 4.0) and first.t == 0.0  # put at the paper's start
    with page.expect_download() as dl:
        page.get_by_test_id("download-csv").click()
    p = tmp_path / "trajectory.csv"
    dl.value.save_as(p)
    assert p.read_text().splitlines()[0] == ",".join(COLUMNS)
    page.get_by_test_id("reset").click()
    wait_for(lambda: readout(page, "mode-readout") == "balance", timeout=ROBOT_S)
    runs = page.get_by_test_id("runs").inner_text()
    assert server.run_dir.name in runs


def test_downloads_refuse_path_traversal(page, server):
    req = page.context.request  # the browser's own session cookie
    for path in ("/api/runs/..%2F..%2F..%2Fetc%2Fpasswd/log.mcap", "/api/runs/%2e%2e/log.mcap",
                 f"/api/runs/{server.run_dir.name}/csv/..%2F..%2Fapp.csv",
                 "/static/..%2Fapp.py", "/static/%2e%2e/%2e%2e/cli.py"):
        r = req.get(server.base + path)
        assert r.status in (400, 404), path
        assert b"root:" not in r.body() and b"import" not in r.body()


def test_a_wrong_token_is_refused_and_can_send_nothing(browser, server, tmp_path):
    ns0 = time.monotonic_ns()
    ctx = browser.new_context()
    pg = ctx.new_page()
    r = pg.goto(server.base + "/?token=not-the-token-at-all")
    assert r.status == 401
    assert pg.get_by_test_id("estop").count() == 0
    # a WebSocket from this page is refused before any command could be sent
    opened = pg.evaluate("""() => new Promise(res => {
        const ws = new WebSocket(`ws://${location.host}/ws`);
        ws.onopen = () => { ws.send(JSON.stringify({type: 'estop'})); res(true); };
        ws.onerror = () => res(false);
    })""")
    assert opened is False
    pg.screenshot(path=tmp_path / "console-401.png")
    ctx.close()
    ns1 = time.monotonic_ns()
    # the log is written in order: once it holds a sample from after the attempt, it holds
    # any command the attempt could have made
    logged(server, "sim/truth", lambda m: m.mono_ns > ns1)
    assert not [m for m in log_msgs(server.log, "supervisor/command")
                if isinstance(m, M.Mode) and m.mode == "idle" and m.mono_ns > ns0]
    ctx = browser.new_context()
    ok = ctx.new_page()  # the robot never saw it
    ok.goto(server.url)
    wait_for(lambda: readout(ok, "mode-readout") not in ("-", ""), timeout=LOAD_S)
    assert readout(ok, "mode-readout") != "estop"
    ctx.close()


def test_a_touch_drag_on_the_stick_drives(page, server):
    fresh(page, server)
    box = page.get_by_test_id("joystick-left").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    cdp = page.context.new_cdp_session(page)  # real touch input, as a touch screen gives it

    def touch(kind, y):
        pts = [] if kind == "touchEnd" else [{"x": cx, "y": y, "id": 1}]
        cdp.send("Input.dispatchTouchEvent", {"type": kind, "touchPoints": pts})

    touch("touchStart", cy)
    for k in range(1, 6):
        touch("touchMove", cy - 10 * k)
    wait_for(lambda: readout(page, "mode-readout") == "manual", timeout=ROBOT_S)
    assert float(readout(page, "drive-readout").split(",")[0]) > 0.5
    touch("touchEnd", cy)
    wait_for(lambda: readout(page, "mode-readout") == "balance", timeout=ROBOT_S)
    cdp.detach()
