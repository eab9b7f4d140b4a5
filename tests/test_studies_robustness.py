"""Monte Carlo robustness studies: reproducible, chunking-independent, honest criteria."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gyrover.cli import main
from gyrover.params import PHYS_NAMES, Params
from gyrover.scenario import load_scenario
from gyrover.sim import simulate
from gyrover.studies.robustness import robustness, variations


def test_variations_do_not_depend_on_the_number_of_runs():
    sc = load_scenario("position", "improved")
    a, pa = variations(sc, 5, seed=4)
    b, pb = variations(sc, 9, seed=4)
    np.testing.assert_array_equal(a, b[:5])
    np.testing.assert_array_equal(pa, pb[:5])
    c, _ = variations(sc, 5, seed=5)
    assert not np.array_equal(a, c)
    nominal = sc.params.as_array()
    ratio = pb / nominal
    assert np.all(np.abs(ratio[:, :3] - 1) <= 0.1 + 1e-12)  # m, R, Ix within +-10 %
    assert np.any(np.abs(ratio[:, :3] - 1) > 0.01)


def test_study_is_reproducible_and_chunking_independent():
    kw = dict(runs=6, seed=3, overrides={"realism": "ideal", "duration": 4.0})
    a = robustness("balance", "paper", **kw)
    b = robustness("balance", "paper", chunk=4, **kw)
    assert a == b
    assert a["runs"] == 6
    # the success count is the criterion applied to each run, simulated one at a time
    # (ideal robot: no noise, so the run's seed plays no part)
    sc = load_scenario("balance", "paper", overrides={"realism": "ideal", "duration": 4.0})
    s0, pp = variations(sc, 6, seed=3)
    ok, fell, slow = [], [], []
    for i in range(6):
        plant = Params(**dict(zip(PHYS_NAMES, pp[i], strict=True)))
        r = simulate(sc.controller, s0[i], plant_params=plant, ctrl_params=sc.params,
                     gains=sc.gains, duration=4.0)
        f = r.final_state
        fell.append(r.fell)
        up = not r.fell and abs(f["beta"] - math.pi / 2) < 0.02  # the balance criterion
        ok.append(up)
        slow.append(up and abs(f["alpha_dot"]) < 0.5 * abs(s0[i, 5])
                    and abs(f["gamma_dot"]) < 0.5 * abs(s0[i, 7]))
    assert a["success"] == sum(ok) and a["fell"] == sum(fell)
    assert a["rates_below_0.5_of_start"] == sum(slow)
    assert 0 < sum(ok) < 6  # the study is not trivially all or nothing


def test_prop1_is_not_robust_to_model_mismatch():
    """A finding, measured: with the computed-torque transform using the nominal model and
    the plant's m, R, Ix off by up to 10 %, Prop. 1 (u6 ~ 1/alpha_dot) loses many runs even
    with exact state knowledge."""
    r = robustness("balance", "paper", runs=20, seed=0,
                   overrides={"realism": "ideal", "duration": 10.0})
    assert r["fell"] >= 4
    assert r["success_rate"] < 0.9
    exact = robustness("balance", "paper", runs=20, seed=0, mismatch=0.0,
                       overrides={"realism": "ideal", "duration": 10.0})
    assert exact["fell"] == 0  # without mismatch the same starts all balance


def test_bad_arguments():
    with pytest.raises(ValueError):
        robustness("balance", "paper", runs=0)
    with pytest.raises(ValueError):
        robustness("balance", "paper", runs=2, mismatch=1.5)
    with pytest.raises(ValueError):
        robustness("balance", "paper", runs=2, overrides={"nonsense": 1})


def test_cli_json(capsys):
    code = main(["robustness", "position", "--controller", "improved", "--runs", "4",
                 "--set", "realism=ideal", "--set", "duration=20", "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    s = json.loads(out.out)
    assert s["runs"] == 4 and "time_to_goal" in s and "max_abs_lean_error" in s
    code = main(["robustness", "position", "--runs", "2", "--set", "foo=1"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
