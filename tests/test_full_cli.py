"""``gyrover run ... --robot full``: the issue's done-when command, the full
trajectory columns, and bad input (one line on stderr, exit 2)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gyrover.cli import main
from gyrover.full.run import COLUMNS


def run_cli(capsys, *args: str):
    code = main(list(args))
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_stand_lqr_done_when(tmp_path, capsys):
    # gyrover run stand --robot full --controller lqr --set beta0=1.67 --duration 60
    code, out, err = run_cli(capsys, "run", "stand", "--robot", "full", "--controller", "lqr",
                             "--set", "beta0=1.67", "--duration", "60", "--json",
                             "--out", str(tmp_path))
    assert code == 0, err
    s = json.loads(out)
    assert s["end_reason"] == "running" and not s["fell"]
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert tuple(header) == COLUMNS
    data = np.loadtxt(tmp_path / "trajectory.csv", delimiter=",", skiprows=1)
    col = {n: data[:, i] for i, n in enumerate(header)}
    t = col["t"]
    assert t[-1] == pytest.approx(60.0)
    last10 = t >= 50.0
    lean = np.abs(col["beta"][last10] - math.pi / 2)
    drift = np.hypot(col["x"] - col["x"][0], col["y"] - col["y"][0])
    assert lean.max() < 0.01  # settles: lean error below 0.01 rad for the last 10 s
    assert drift.max() < 0.5  # the contact point stays within 0.5 m of its start
    assert s["lean_error_last_10s"] == pytest.approx(lean.max())
    assert s["max_contact_drift"] == pytest.approx(drift.max())
    assert s["settled"] is True
    assert (col["normal_force"] > 0).all()
    assert (col["friction_use"] < s["mu"]).all()
    assert s["final_state"]["beta"] == col["beta"][-1]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary == s


def test_none_controller_disk_and_full(capsys):
    code, out, err = run_cli(capsys, "run", "balance", "--controller", "none", "--json",
                             "--duration", "2")
    assert code == 0, err
    assert json.loads(out)["controller"] == "none"
    code, out, err = run_cli(capsys, "run", "stand", "--robot", "full", "--controller", "none",
                             "--json", "--duration", "3")
    assert code == 0, err
    s = json.loads(out)
    assert s["fell"] and s["end_reason"] in ("fell", "tilt rate", "tilt range")


@pytest.mark.parametrize("args, match", [
    (["run", "stand"], "needs --robot full"),
    (["run", "stand", "--robot", "full", "--set", "m=7"], "per-body masses"),
    (["run", "stand", "--robot", "full", "--set", "tilt_locked=maybe"], "true or false"),
    (["run", "stand", "--robot", "full", "--set", "realism=paper", "--set",
      "act_torque_lag=0.01"], "does not apply to the full robot"),
    (["run", "stand", "--robot", "full", "--set", "realism=fancy"], "unknown realism"),
    (["run", "stand", "--robot", "full", "--set", "realism=paper", "--set", "gyro_noise=-1"],
     "gyro_noise"),
    (["run", "stand", "--robot", "full", "--set", "realism=paper", "--set", "gyro_nois=1"],
     "unknown key"),
    (["run", "stand", "--robot", "full", "--set", "realism=paper", "--set",
      "enc_swing_cpr=0"], "enc_swing_cpr"),
    (["run", "stand", "--robot", "full", "--set", "enc_gimbal_cpr=1000"], "need a realism"),
    (["run", "stand", "--robot", "full", "--set", "push=true"], "does not apply"),
    (["run", "stand", "--robot", "full", "--set", "m_w=-1"], "m_w"),
    (["run", "stand", "--robot", "full", "--set", "Iz_f=1"], "twice the transverse"),
    (["run", "stand", "--robot", "full", "--set", "beta0=nan"], "finite"),
    (["run", "stand", "--robot", "full", "--set", "h_comp=2"], "h_comp"),
    (["run", "stand", "--robot", "full", "--set", "control_period=0"], "continuous"),
    (["run", "stand", "--robot", "full", "--controller", "lqr", "--set", "tilt_locked=true"],
     "tilt_locked must be false"),
    (["run", "stand", "--robot", "full", "--controller", "paper"], "unknown controller"),
])
def test_bad_input(capsys, args, match):
    code, out, err = run_cli(capsys, *args)
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert match in err


def test_bad_inner_loop(capsys):
    code, out, err = run_cli(capsys, "run", "position", "--robot", "full", "--set",
                             "inner_loop=fast")
    assert code == 2 and "inner_loop" in err and len(err.strip().splitlines()) == 1


def test_engine_numpy_gives_the_compiled_runs_bits(tmp_path, capsys):
    # --engine numpy (the reference loop) on the full robot: the same trajectory.csv and
    # summary as the compiled driver, byte for byte
    outs = []
    for engine in ("numba", "numpy"):
        d = tmp_path / engine
        code, out, err = run_cli(capsys, "run", "stand", "--robot", "full", "--set",
                                 "beta0=1.62", "--duration", "0.15", "--engine", engine,
                                 "--json", "--out", str(d))
        assert code == 0, err
        outs.append((out, (d / "trajectory.csv").read_bytes()))
    assert outs[0] == outs[1]


def test_robot_key_in_a_scenario_file(tmp_path, capsys):
    # one loader: the key robot chooses the robot, --robot wins over it
    f = tmp_path / "s.toml"
    f.write_text('robot = "full"\nbeta0 = 1.60\n')
    code, out, err = run_cli(capsys, "run", "stand", "--scenario", str(f), "--json",
                             "--duration", "0.5")
    assert code == 0, err
    assert json.loads(out)["robot"] == "full"
    code, out, err = run_cli(capsys, "run", "balance", "--scenario", str(f), "--robot", "disk",
                             "--json", "--duration", "0.2")
    assert code == 0, err
    assert "onboard" not in json.loads(out)  # the disk's summary: no on-board loop


@pytest.mark.parametrize("args, match", [
    (["run", "balance", "--set", "robot=moon"], "robot: expected disk or full"),
    (["run", "balance", "--robot", "full", "--set", "m_w=abc"], "m_w: expected a number"),
    (["run", "balance", "--robot", "full", "--set", "k_yaw=inf"], "finite"),
    (["run", "balance", "--robot", "full", "--set", "beta0=0.1"], "already fallen"),
    (["run", "balance", "--robot", "full", "--set", "theta0=4"], "theta0"),
    (["run", "balance", "--robot", "full", "--set", "inner_loop=fast"], "inner_loop"),
])
def test_bad_input_one_loader(capsys, args, match):
    code, out, err = run_cli(capsys, *args)
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert match in err


def test_disk_engines_refuse_a_full_robot_scenario():
    from gyrover.scenario import ScenarioError, engine_kwargs, load_scenario

    sc = load_scenario("stand", "none", overrides={"robot": "full"})
    assert sc.kind == "full" and sc.full.onboard == "none"
    with pytest.raises(ScenarioError, match="disk model only"):
        engine_kwargs(sc)
