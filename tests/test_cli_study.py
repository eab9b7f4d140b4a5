"""gyrover roa / gyrover sweep (gyrover.cli_study): output files, JSON, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gyrover.cli import main


def run_cli(capsys, *args):
    code = main(list(args))
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_cli_roa_balance(tmp_path, capsys):
    code, out, err = run_cli(capsys, "roa", "balance", "--beta0-offset=-0.5:0.5:3",
                             "--beta-dot0=-0.5:0.5:3", "--alpha-dot0", "0.7", "--duration", "5",
                             "--json", "--out", str(tmp_path), "--no-progress")
    assert code == 0, err
    s = json.loads(out)
    assert s["n_runs"] == 9
    assert json.loads((tmp_path / "summary.json").read_text()) == s
    assert (tmp_path / "roa_balance.png").exists()
    z = np.load(tmp_path / "roa_balance.npz")
    assert z["converged"].shape == (3, 3, 1) and z["converged"].sum() == s["n_converged"]
    # the summary's counts are those of the maps, and D is what in_domain_D says
    conv, inD = z["converged"], z["in_D"]
    assert s["n_in_D"] == inD.sum() and s["n_converged_in_D"] == (conv & inD).sum()
    assert s["fraction_of_D_converged"] == (conv & inD).sum() / inD.sum()
    assert 0 < inD.sum() < 9


def test_cli_sweep(tmp_path, capsys):
    code, out, err = run_cli(capsys, "sweep", "balance", "--param", "k2=0.5:2:2", "--runs", "3",
                             "--duration", "3", "--json", "--out", str(tmp_path))
    assert code == 0, err
    s = json.loads(out)
    assert s["n_runs"] == 6 and len(s["grid"]) == 2 and s["grid"][1]["k2"] == 2.0
    assert (tmp_path / "sweep_balance.png").exists()
    code, out, err = run_cli(capsys, "sweep", "balance", "--param", "k2=1", "--runs", "2",
                             "--duration", "1")
    assert code == 0, err
    assert "success" in out


@pytest.mark.parametrize("args", [
    ("sweep", "position", "--param", "k3=2:1:x"),
    ("sweep", "position", "--param", "k3=3:2:4"),
    ("sweep", "position", "--param", "nosuch=1:2:3"),
    ("sweep", "balance", "--param", "k2=inf"),
    ("sweep", "balance", "--param", "k2"),
    ("sweep", "balance", "--param", "k2=1", "--param", "k2=2"),
    ("sweep", "balance", "--vary", "x0=2:1"),
    ("sweep", "balance", "--runs", "0"),
    ("sweep", "balance", "--set", "k9=1"),
    ("sweep", "balance", "--controller", "nosuch"),
    ("roa", "balance", "--x0", "1:2:3"),
    ("roa", "position", "--beta-dot0", "1:2:3"),
    ("roa", "balance", "--alpha-dot0", "0"),
    ("roa", "balance", "--duration", "-1"),
    ("roa", "balance", "--beta0-offset", "1:x:2"),
    ("roa", "nosuch"),
    ("roa", "balance", "--stop-at-goal"),
    ("sweep", "balance", "--stop-at-goal"),
])
def test_cli_bad_input(capsys, args):
    code, out, err = run_cli(capsys, *args)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("gyrover: error:"), err
    assert "Traceback" not in err
