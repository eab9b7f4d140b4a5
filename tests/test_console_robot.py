"""The console on the on-board system: ``gyrover robot --open`` (six processes; the console
mounted at /console by the communication server), in headless Chromium.

Without Chromium these fail (``make test`` installs it: scripts/system-deps)."""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from chromium import ARGS, chromium_path
from console_proc import log_msgs, wait_for

from gyrover.system import messages as M

pytestmark = pytest.mark.timeout(400)


@pytest.fixture(scope="module")
def robot(tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "r1"
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1] / "src") + os.pathsep + \
        env.get("PYTHONPATH", "")
    p = subprocess.Popen(
        [sys.executable, "-m", "gyrover", "robot", "--open", "--clock", "real", "--mode",
         "balance", "--duration", "200", "--set", "control_period=0.005", "--run-dir", str(run)],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
    url = None
    for line in p.stdout:  # "console: http://127.0.0.1:PORT/console/?token=..."
        m = re.search(r"console: (\S+)", line)
        if m:
            url = m.group(1)
            break
    assert url, "gyrover robot --open printed no console URL"
    yield p, url, run
    p.send_signal(signal.SIGTERM)
    try:
        p.wait(60)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()


@pytest.fixture(scope="module")
def browser():
    exe = chromium_path()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=exe, args=ARGS)
        yield b
        b.close()


def readout(pg, tid: str) -> str:
    return pg.get_by_test_id(tid).inner_text().strip()


def test_console_drives_the_onboard_system(robot, browser, tmp_path):
    proc, url, run = robot
    base = url.split("/console/")[0]
    ctx = browser.new_context(viewport={"width": 1480, "height": 1000}, accept_downloads=True)
    pg = ctx.new_page()
    assert pg.goto(base + "/console/?token=wrong-token-0123456789").status == 401
    pg.goto(url)
    assert pg.url == base + "/console/"
    assert any(c["name"] == "gyrover_session" and c["httpOnly"] for c in ctx.cookies())
    wait_for(lambda: readout(pg, "role-readout") == "driver", timeout=30)
    # the programs warm up before the run starts: a minute or more on a loaded machine
    wait_for(lambda: readout(pg, "t-readout") != "-", timeout=200)
    pg.reload()  # the gains of the law that now runs
    wait_for(lambda: pg.locator('[data-testid$="-kp"]').count() == 1, timeout=20)
    kp = pg.locator('[data-testid$="-kp"]')
    kp.fill("-1")
    pg.get_by_test_id("params-apply").click()
    wait_for(lambda: "kp" in readout(pg, "params-message"), timeout=10)  # refused on board
    with pg.expect_download() as dl:
        pg.get_by_test_id("download-log").click()
    log = tmp_path / "log.mcap"
    dl.value.save_as(log)
    assert len(log_msgs(log, "sim/truth")) > 10  # the robot's log, through the page
    box = pg.get_by_test_id("joystick-left").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    ns0 = time.monotonic_ns()
    pg.mouse.move(cx, cy)
    pg.mouse.down()
    pg.mouse.move(cx, cy - 30, steps=4)  # a gentle push forward

    def ended() -> bool:
        return readout(pg, "ended-readout") != "-"

    # the drive takes (manual), or the run ends
    seen = wait_for(lambda: "manual" if readout(pg, "mode-readout") == "manual"
                    else "ended" if ended() else None, timeout=90)
    pg.screenshot(path=tmp_path / "console-robot.png")
    pg.mouse.up()
    if seen == "manual":  # the drive took; the let-go ends it
        wait_for(lambda: readout(pg, "mode-readout") == "balance" or ended(), timeout=90)
    # a fall is a failure (it passed before, printed); the run may only end by its duration
    assert readout(pg, "ended-readout") not in ("fell", "down"), \
        f"the on-board robot fell during the drive: {readout(pg, 'status-message')}"

    def drive_logged():  # the recorder writes in chunks: wait for the let-go's
        joy = [m for m in log_msgs(run / "log.mcap", "supervisor/command")
               if isinstance(m, M.Joystick) and m.mono_ns >= ns0]
        return joy if joy and not joy[-1].deadman else None

    joy = wait_for(drive_logged, timeout=90)
    assert [m for m in joy if m.deadman and m.speed > 0]  # the held stick, recorded
    ctx.close()
