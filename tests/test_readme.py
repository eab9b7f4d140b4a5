"""The README as a contract: every ``$ gyrover ...`` line and every Python snippet of
README.md runs, as written but shortened (durations, grid sizes, run counts), in a fresh
folder and in README order (the log the robot writes is the one ``log export`` reads), so
that none can drift from the code again.

Two kinds of line are not run here, each for a stated reason, and each named with the test
that covers it: ``reproduce`` (the report, many minutes; tests/test_report_experiments.py
runs it with ``--quick``) and lines that are templates (``...``).
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
TEXT = README.read_text()

#: lines not run, with the test that runs what they show
COVERED_ELSEWHERE = {
    "gyrover reproduce --out report":
        "tests/test_report_experiments.py::test_report_markdown_and_html",
    "gyrover robot --hardware python:my_driver:MyGyrover ...":
        "tests/test_system_launcher.py::"
        "test_a_driver_without_the_true_state_runs_the_robot_and_is_disarmed",
}

#: (pattern, replacement) applied in order: the same command, shorter
SHORTER = [
    (r"--duration \d+(\.\d+)?", "--duration 0.5"),
    (r"--runs \d+", "--runs 3"),
    (r"(--param \w+=[\d.]+:[\d.]+):\d+", r"\1:2"),
]
#: options added where a command would otherwise run long (appended, README order kept)
EXTRA = {
    # the numpy reference loop gives the compiled engine's bits (tests/test_batch.py) and
    # compiles nothing: the line's options and outputs are what this test is about
    "gyrover run ": ["--duration", "0.5", "--engine", "numpy"],
    "gyrover roa balance": ["--beta0-offset", "-0.05:0.05:2", "--beta-dot0", "-0.1:0.1:2",
                            "--duration", "0.5", "--no-progress"],
    "gyrover roa position": ["--x0", "1:2:2", "--y0", "1:2:2", "--duration", "0.5",
                             "--no-progress"],
    "gyrover sweep": ["--runs", "2", "--duration", "0.5", "--no-progress"],
    "gyrover console": ["--port", "0", "--duration", "2", "--engine", "numpy"],
    "gyrover robot --open": ["--engine", "numpy"],
    "gyrover robot --headless": ["--engine", "numpy"],
    "gyrover robustness": ["--set", "duration=0.5"],
}


def _commands() -> list[str]:
    out = []
    for block in re.findall(r"```console\n(.*?)```", TEXT, flags=re.S):
        for line in block.splitlines():
            if line.startswith("$ "):
                out.append(re.sub(r"\s+#.*$", "", line[2:]).strip())
    return out


def _snippets() -> list[str]:
    return re.findall(r"```python\n(.*?)```", TEXT, flags=re.S)


COMMANDS = _commands()


def _shorten(cmd: str) -> list[str]:
    for pat, rep in SHORTER:
        cmd = re.sub(pat, rep, cmd)
    args = shlex.split(cmd)
    for prefix, extra in EXTRA.items():
        if cmd.startswith(prefix):
            args += [a for i, a in enumerate(extra)
                     if not (a.startswith("--") and a in args)
                     and not (i and extra[i - 1].startswith("--") and extra[i - 1] in args)]
    return args


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("readme")


def test_the_readme_has_its_commands():
    assert len(COMMANDS) >= 20 and len(_snippets()) >= 4
    for line in COVERED_ELSEWHERE:
        assert line in COMMANDS, f"{line!r} is no longer in the README: update this test"
    for test in COVERED_ELSEWHERE.values():
        path, name = test.split("::")
        assert f"def {name}(" in (README.parent / path).read_text(), test


@pytest.mark.parametrize("cmd", [c for c in COMMANDS if c not in COVERED_ELSEWHERE])
def test_every_readme_command_runs(cmd, folder):
    args = _shorten(cmd)
    assert args[0] == "gyrover"
    r = subprocess.run([sys.executable, "-m", "gyrover", *args[1:]], cwd=folder,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"{' '.join(args)}\n{r.stderr[-3000:]}"
    if args[1] in ("console",) or "--open" in args:
        assert re.search(r"console: http://127\.0\.0\.1:\d+/", r.stdout), r.stdout


@pytest.mark.parametrize("k", range(len(_snippets())))
def test_every_readme_snippet_runs(k, folder, monkeypatch):
    code = _snippets()[k].replace("duration=15", "duration=0.5, engine='numpy'").replace(
        "duration=10.0", "duration=0.5").replace("duration=5.0", "duration=0.5").replace(
        "num_envs=1000", "num_envs=4")
    monkeypatch.chdir(folder)
    if "gym." in code and "import gymnasium" not in code:  # imported in the snippet before
        code = "import gymnasium as gym\n" + code
    exec(compile(code, f"README snippet {k + 1}", "exec"), {})
