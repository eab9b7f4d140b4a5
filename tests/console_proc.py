"""Start the console as a user would (``python -m gyrover console``) for the tests."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import urlsplit


class ConsoleProcess:
    """A running ``gyrover console`` on 127.0.0.1 and a free port."""

    def __init__(self, runs: Path, *extra: str):
        env = dict(os.environ)
        src = str(Path(__file__).resolve().parents[1] / "src")
        env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
        self.runs = runs
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "gyrover", "console", "--port", "0", "--runs", str(runs),
             *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        line = self.proc.stdout.readline()
        m = re.search(r"console: (\S+)", line)
        if not m:
            self.proc.kill()
            raise RuntimeError(f"console did not start: {line!r} {self.proc.stderr.read()!r}")
        self.url = m.group(1)
        self.run_dir = Path(self.proc.stdout.readline().split("run: ", 1)[1].strip())
        u = urlsplit(self.url)
        self.base = f"{u.scheme}://{u.netloc}"
        self.netloc = u.netloc
        self.token = u.query.split("token=", 1)[1]
        self.log = self.run_dir / "log.mcap"

    def alive(self) -> bool:
        """Still running (else its stderr is in the AssertionError)."""
        if self.proc.poll() is not None:
            raise AssertionError(f"gyrover console exited {self.proc.returncode}: "
                                 f"{self.proc.stderr.read()[-2000:]}")
        return True

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 60.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode

    def stop_cleanly(self) -> None:
        """SIGTERM; AssertionError with the console's stderr unless it exits 0."""
        rc = self.stop()
        assert rc == 0, f"gyrover console exited {rc}: {self.proc.stderr.read()[-2000:]}"


def wait_for(pred, timeout: float = 10.0, period: float = 0.05):
    """Poll ``pred`` until it returns a truthy value; that value, or AssertionError."""
    t_end = time.monotonic() + timeout
    while True:
        v = pred()
        if v:
            return v
        if time.monotonic() > t_end:
            raise AssertionError(f"condition not met within {timeout} s")
        time.sleep(period)


def log_msgs(path, topic: str) -> list:
    """The messages of one topic (``sim/truth``, ``supervisor/command``, ...) of a flight
    log, read as ``gyrover log`` reads them."""
    from gyrover.system.recorder import read_log

    return [m for tp, m, _ns in read_log(path) if tp == topic]
