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
        (["--set", "beta=1"], "unknown key 'beta' (did you mean 'beta0'"),
        (["--set", "gama0=1"], "did you mean 'gamma0'"),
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


def test_an_unknown_key_is_one_short_line_with_a_suggestion(capsys):
    code, _, err = run_cli(capsys, "run", "balance", "--set", "foo=1")
    assert code == 2 and "did you mean" not in err  # nothing close: no guess
    assert "gyrover keys" in err and len(err) < 120  # not the 1,160-character list of keys


@pytest.mark.parametrize("task", ["position", "line"])
def test_a_gain_outside_the_propositions_bounds_says_how_to_fix_it(task, capsys):
    code, _, err = run_cli(capsys, "run", task, "--set", "k3=5")
    assert code == 2 and err.count("\n") == 1
    assert "k3 must be < alpha_dot_max = 4.0" in err and "raise alpha_dot_max above it" in err


def test_did_you_mean():
    from gyrover._hints import did_you_mean

    assert (did_you_mean("beta", ["beta0", "beta_dot0", "m"])
            == " (did you mean 'beta0' or 'beta_dot0'?)")
    assert did_you_mean("k11", ["k1", "k2", "duration"]) == " (did you mean 'k1'?)"
    assert did_you_mean("zzz", ["beta0", "m"]) == ""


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


@pytest.mark.parametrize("value", ["2", "0.5", "yes", "nan"])
def test_bad_switch_gain_one_line_exit_2(value, capsys):
    code, out, err = run_cli(capsys, "run", "line", "--controller", "improved", "--set",
                             f"turn_planning={value}", "--duration", "0.01")
    assert code == 2 and err.count("\n") == 1 and "turn_planning" in err


def test_switch_gain_from_toml_and_text(tmp_path, capsys):
    """A yes/no gain takes TOML true/false, or true/false/1/0 as text."""
    from gyrover.scenario import load_scenario

    f = tmp_path / "s.toml"
    f.write_text("[controller]\nturn_planning = false\n")
    assert load_scenario("line", "improved", file=f).gains.turn_planning is False
    for text, want in (("TRUE", True), ("false", False), ("1", True), ("0", False)):
        sc = load_scenario("line", "improved", overrides={"turn_planning": text})
        assert sc.gains.turn_planning is want


def test_the_cli_task_list_and_tolerance_are_the_tasks():
    from gyrover import cli
    from gyrover.tasks import LEAN_TOLERANCE, task_names

    assert cli.TASKS == tuple(task_names())
    assert cli.LEAN_TOLERANCE == LEAN_TOLERANCE


def test_help_imports_no_simulator():
    # `gyrover --help` and every command's --help load click, not numpy / numba / sympy
    code = ("import sys\n"
            "from gyrover.cli import main\n"
            "for args in (['--help'], ['run', '--help'], ['robot', '--help'], ['sweep', '--help'],"
            " ['log', 'info', '--help'], ['console', '--help'], ['animate', '--help']):\n"
            "    assert main(args) == 0, args\n"
            "heavy = sorted(m for m in ('numpy', 'numba', 'sympy', 'scipy', 'pydantic',"
            " 'gyrover.scenario') if m in sys.modules)\n"
            "assert not heavy, heavy\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]


def test_the_cli_durations_are_the_scenarios():
    from gyrover import cli
    from gyrover.scenario import load_scenario

    for task, d in cli.DURATIONS.items():
        sc = load_scenario(task, cli.CONTROLLER_NAMES[task][0],
                           robot="full" if task == "stand" else None)
        assert sc.sim.duration == d, task


def test_the_cli_controller_lists_are_the_registry():
    from gyrover import cli
    from gyrover.control import list_controllers
    from gyrover.scenario import load_scenario

    for task, names in cli.CONTROLLER_NAMES.items():
        assert sorted(names) == sorted(c.name for c in list_controllers(task)), task
        # the first is the default of `gyrover run TASK`
        robot = "full" if task == "stand" else None
        assert load_scenario(task, names[0], robot=robot).controller.name == names[0]


def test_help_cuts_no_command_and_every_option_has_help(capsys):
    import click

    from gyrover.cli import _register_extensions, cli

    code, out, _ = run_cli(capsys, "--help")
    assert code == 0
    assert "experiments of Sec. 7 and write the report." in out
    assert "programs of Sec. 7 and run the robot." in out
    _register_extensions()

    def walk(cmd, path):
        if isinstance(cmd, click.Group):
            for name, sub in cmd.commands.items():
                yield from walk(sub, [*path, name])
        else:
            for p in cmd.params:
                if isinstance(p, click.Option) and not p.help:
                    yield " ".join(path) + " " + p.opts[0]

    assert list(walk(cli, ["gyrover"])) == []
