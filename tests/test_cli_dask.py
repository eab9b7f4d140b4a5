"""`gyrover sweep --dask ADDRESS` against a live cluster started the way users start one:
`dask scheduler --scheduler-file F` and `dask worker --scheduler-file F` as separate
processes on loopback. The JSON it prints equals the local run's byte for byte, except
the two fields that report wall-clock time (``wall_time_s`` and
``trajectory_steps_per_s``)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import distributed  # noqa: F401  (a declared dev dependency: a broken install fails here)

BIN = Path(sys.executable).parent
#: Fields that report wall-clock time: the only ones allowed to differ.
WALL_CLOCK_FIELDS = ("wall_time_s", "trajectory_steps_per_s")
SWEEP = ["sweep", "position", "--controller", "improved", "--param", "v_cruise=0.6:1.2:3",
         "--runs-per-point", "16", "--duration", "5", "--seed", "777", "--json"]


def _start(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(args, stdout=log.open("w"), stderr=subprocess.STDOUT,
                            start_new_session=True)


def _stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGTERM)
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(5)


def _wait_workers(address: str, n: int, timeout: float = 60.0) -> None:
    from distributed import Client

    with Client(address, timeout="20s", set_as_default=False) as c:
        c.wait_for_workers(n, timeout=timeout)


def _masked(text: str) -> str:
    for f in WALL_CLOCK_FIELDS:
        text, k = re.subn(rf'"{f}": [^,\n}}]+', f'"{f}": <wall clock>', text)
        assert k == 1, f
    return text


def _gyrover(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gyrover", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_sweep_on_a_live_scheduler_equals_the_local_run(tmp_path):
    f = tmp_path / "scheduler.json"
    sched = _start([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                    "--no-dashboard", "--scheduler-file", str(f)], tmp_path / "scheduler.log")
    worker = None
    try:
        deadline = time.monotonic() + 60
        while not (f.exists() and f.stat().st_size) and time.monotonic() < deadline:
            assert sched.poll() is None, (tmp_path / "scheduler.log").read_text()
            time.sleep(0.2)
        address = json.loads(f.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        worker = _start([str(BIN / "dask"), "worker", "--scheduler-file", str(f),
                         "--nworkers", "2", "--nthreads", "1", "--host", "127.0.0.1",
                         "--no-dashboard"], tmp_path / "worker.log")
        _wait_workers(address, 2)
        local = _gyrover(SWEEP, tmp_path)
        remote = _gyrover([*SWEEP, "--dask", address], tmp_path)
    finally:
        for p in (worker, sched):
            if p is not None:
                _stop(p)
    assert local.returncode == 0, local.stderr
    assert remote.returncode == 0, remote.stderr
    assert json.loads(remote.stdout)["n_runs"] == 48
    assert _masked(remote.stdout) == _masked(local.stdout)


def test_unreachable_scheduler_is_one_line_exit_2(tmp_path):
    r = _gyrover([*SWEEP[:-1], "--dask", "tcp://127.0.0.1:9"], tmp_path)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Dask scheduler" in r.stderr
