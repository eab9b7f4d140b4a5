"""Command line: outputs, summary/CSV agreement, and bad input (one line, exit 2)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from gyrover.cli import main


def run_cli(capsys, *args: str):
    code = main(list(args))
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_run_balance_json_and_outputs(tmp_path, capsys):
    code, out, err = run_cli(capsys, "run", "balance", "--duration", "3", "--json",
                             "--out", str(tmp_path), "--set", "beta0=1.65")
    assert code == 0, err
    s = json.loads(out)
    for key in ("task", "controller", "fell", "t_fall", "final_state", "final_lean_error",
                "max_abs_lean_error", "sigma", "in_domain_D"):
        assert key in s
    assert set(s["final_state"]) == {"x", "y", "alpha", "beta", "gamma", "alpha_dot",
                                     "beta_dot", "gamma_dot"}
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:11] == ["t", "x", "y", "alpha", "beta", "gamma", "alpha_dot", "beta_dot",
                           "gamma_dot", "u1", "u2"]
    data = np.loadtxt(tmp_path / "trajectory.csv", delimiter=",", skiprows=1)
    last = dict(zip(header, data[-1], strict=True))
    assert last["t"] == pytest.approx(3.0)
    for k, v in s["final_state"].items():
        assert last[k] == v  # full precision: the summary is the last row
    assert s["final_lean_error"] == last["beta"] - math.pi / 2
    assert s["max_abs_lean_error"] >= np.max(np.abs(data[:, 4] - math.pi / 2))
    assert json.loads((tmp_path / "summary.json").read_text()) == s


def test_scenario_file_and_set_override(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text("beta0 = 1.7\nalpha_dot0 = 0.4\nduration = 1.0\ncontrol_period = 0.002\n")
    code, out, err = run_cli(capsys, "run", "balance", "--scenario", str(f), "--json",
                             "--set", "alpha_dot0=-0.4")
    assert code == 0, err
    s = json.loads(out)
    assert s["control_period"] == 0.002
    assert s["final_state"]["alpha_dot"] < 0  # the override won: s0 = -1 branch of eq. (8)


def test_continuous_control_from_cli(capsys):
    code, out, err = run_cli(capsys, "run", "balance", "--set", "control_period=0",
                             "--duration", "5", "--json")
    assert code == 0, err
    s = json.loads(out)
    assert s["control_period"] == 0 and not s["fell"]


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--set", "foo=1"], "unknown key 'foo'"),
        (["--set", "m=abc"], "m: expected a number"),
        (["--set", "m=-1"], "m"),
        (["--set", "R=0"], "R"),
        (["--set", "k1=nan"], "finite"),
        (["--set", "x0=inf"], "finite"),
        (["--set", "m=1e308"], "m g R"),  # finite, but m g R overflows
        (["--set", "Ix=1e-320"], "1 / (Ix (Iz + m R^2))"),
        (["--set", "beta0=3.5"], "beta0"),
        (["--set", "beta0=0.1"], "fallen"),
        (["--set", "control_period=-1"], "control_period"),
        (["--set", "duration=0"], "duration"),
        (["--set", "novalue"], "KEY=VALUE"),
        (["--set", "alpha_dot0=0", "--set", "beta0=1.7"], "gamma_dot0"),
        (["--scenario", "/nonexistent/file.toml"], "cannot read"),
        (["--controller", "nope"], "unknown controller"),
        (["--bogus"], "No such option"),
    ],
)
def test_bad_input_one_line_exit_2(args, needle, capsys):
    code, out, err = run_cli(capsys, "run", "balance", *args)
    assert code == 2
    assert err.count("\n") == 1 and needle in err
    assert "Traceback" not in err


def test_bad_toml(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("beta0 = = 1\n")
    code, _, err = run_cli(capsys, "run", "balance", "--scenario", str(f))
    assert code == 2 and "not valid TOML" in err and err.count("\n") == 1
    f.write_text('beta0 = "upright"\n')
    code, _, err = run_cli(capsys, "run", "balance", "--scenario", str(f))
    assert code == 2 and "beta0" in err


def test_unknown_task(capsys):
    code, _, err = run_cli(capsys, "run", "flying")
    assert code == 2 and err.count("\n") == 1


def test_python_dash_m_matches_entry_point(tmp_path):
    args = ["run", "balance", "--duration", "1", "--json"]
    a = subprocess.run([sys.executable, "-m", "gyrover", *args], capture_output=True, text=True,
                       check=True)
    b = subprocess.run([sys.executable, "-m", "gyrover", "run", "balance", "--set", "m=x"],
                       capture_output=True, text=True)
    assert json.loads(a.stdout)["task"] == "balance"
    assert b.returncode == 2 and b.stderr.count("\n") == 1


@pytest.mark.parametrize("task", ["position", "line"])
def test_tracking_summary_agrees_with_the_last_csv_row(task, tmp_path, capsys):
    code, out, err = run_cli(capsys, "run", task, "--controller", "improved", "--duration",
                             "12", "--json", "--out", str(tmp_path))
    assert code == 0, err
    s = json.loads(out)
    data = np.loadtxt(tmp_path / "trajectory.csv", delimiter=",", skiprows=1)
    x, y = data[-1, 1], data[-1, 2]
    gx, gy = (0.0, 0.0) if task == "position" else (5.0, 0.0)
    assert s["final_distance_to_goal"] == pytest.approx(math.hypot(x - gx, y - gy), abs=1e-15)
    if task == "line":
        assert s["final_distance_to_line"] == pytest.approx(abs(y), abs=1e-15)
    assert s["time_to_goal"] is not None and 0 < s["time_to_goal"] <= 12
    assert not s["fell"]


@pytest.mark.parametrize("args", [
    ("balance", "--controller", "paper"),
    ("balance", "--controller", "paper", "--set", "realism=paper"),
])
def test_engine_option_numpy_equals_numba(args, tmp_path, capsys):
    # both engines run the same kernels with the same operations in the same order: the
    # trajectories are equal bit for bit (docs/numerics.md)
    outs = {}
    for engine in ("numba", "numpy"):
        code, out, err = run_cli(capsys, "run", *args, "--duration", "3", "--engine", engine,
                                 "--json", "--out", str(tmp_path / engine))
        assert code == 0, err
        s = json.loads(out)
        assert s["engine"] == engine
        outs[engine] = s
    assert outs["numba"]["final_state"] == outs["numpy"]["final_state"]
    a = np.loadtxt(tmp_path / "numba" / "trajectory.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(tmp_path / "numpy" / "trajectory.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(a, b)


def test_unknown_engine_is_exit_2(capsys):
    code, _, err = run_cli(capsys, "run", "balance", "--engine", "fortran")
    assert code == 2 and err.count("\n") == 1


def test_json_output_is_valid_json_even_where_a_figure_is_undefined(capsys):
    # a run that never reaches its goal has no time to goal: null, never NaN
    code, out, err = run_cli(capsys, "run", "position", "--duration", "0.5", "--json")
    assert code == 0, err
    s = json.loads(out, parse_constant=lambda c: pytest.fail(f"not JSON: {c}"))
    assert s["time_to_goal"] is None


def test_jsonable_replaces_non_finite_and_numpy():
    from gyrover._json import dumps

    text = dumps({"a": float("nan"), "b": np.float64(np.inf), "c": np.arange(2), "d": [1.5]})
    assert json.loads(text) == {"a": None, "b": None, "c": [0, 1], "d": [1.5]}


@pytest.mark.parametrize("args, reason", [
    (["--set", "beta0=1.65"], "duration"),
    (["--set", "beta0=0.45", "--set", "alpha_dot0=0.05"], "fell"),
    (["--set", "beta0=1.65", "--set", "control_period=0"], "duration"),
])
def test_run_summary_says_how_the_run_ended(args, reason, capsys):
    code, out, err = run_cli(capsys, "run", "balance", "--duration", "2", "--json", *args)
    assert code == 0, err
    s = json.loads(out)
    assert s["end_reason"] == reason
    assert s["fell"] == (reason == "fell")
