"""gyrover.studies.sweep: grids of gains or plant parameters times common random starts."""

from __future__ import annotations

import numpy as np
import pytest

from gyrover.scenario import STATE_KEYS, load_scenario
from gyrover.studies import figures, sampling
from gyrover.studies import sweep as study


def test_sweep_grid_and_common_starts(tmp_path):
    r = study.sweep("balance", "paper", {"k1": [1.0, 3.0], "k2": [0.5, 1.0, 2.0]},
                    runs_per_point=4, duration=4.0)
    assert r["success_rate"].shape == (2, 3)
    assert list(r["axes"]) == ["k1", "k2"]
    s = r["summary"]
    assert s["n_runs"] == 24 and s["n_points"] == 6
    assert np.isnan(r["time_to_goal_mean"]).all()  # balance has no goal
    # every cell is the study of its own point on the same (common) starts: a one-point
    # sweep at that point, the other gain set as a scenario key, gives the same numbers
    for i, k1 in enumerate((1.0, 3.0)):
        for j, k2 in enumerate((0.5, 1.0, 2.0)):
            one = study.sweep("balance", "paper", {"k1": [k1]}, runs_per_point=4,
                              duration=4.0, overrides={"k2": k2})
            assert one["success_rate"][0] == r["success_rate"][i, j]
            assert one["max_lean_mean"][0] == r["max_lean_mean"][i, j]
    assert len(np.unique(r["max_lean_mean"])) > 1  # the gains do change the runs
    # a second call is identical (seeded), a different seed draws other starts
    r2 = study.sweep("balance", "paper", {"k1": [1.0, 3.0], "k2": [0.5, 1.0, 2.0]},
                     runs_per_point=4, duration=4.0)
    np.testing.assert_array_equal(r["max_lean_mean"], r2["max_lean_mean"])
    assert figures.sweep_figure(r, tmp_path / "s.png").exists()


def test_sweep_starts_within_ranges():
    sc = load_scenario("position", "paper")
    s0 = sampling.draw_starts(sc.s0, STATE_KEYS, {"x0": (1.0, 2.0), "alpha0": (-0.5, 0.5)},
                              200, 3)
    assert (s0[:, 0] >= 1).all() and (s0[:, 0] <= 2).all()
    assert (np.abs(s0[:, 2]) <= 0.5).all() and np.ptp(s0[:, 0]) > 0.5
    np.testing.assert_array_equal(s0[:50], sampling.draw_starts(
        sc.s0, STATE_KEYS, {"x0": (1.0, 2.0), "alpha0": (-0.5, 0.5)}, 50, 3))


def test_sweep_plant_parameter_and_monte_carlo():
    r = study.sweep("balance", "paper", {"m": [6.0, 7.0]}, runs_per_point=3, duration=3.0)
    assert r["success_rate"].shape == (2,)
    # a plant-parameter sweep varies the plant only (the controller keeps the nominal
    # model, m = 7): its nominal point is a Monte Carlo on the nominal robot, same starts
    mc = study.monte_carlo("balance", "paper", runs=3, duration=3.0)
    assert mc["summary"]["n_runs"] == 3
    assert mc["success_rate"] == r["success_rate"][1]
    assert mc["max_lean_mean"] == r["max_lean_mean"][1]
    assert r["max_lean_mean"][0] != r["max_lean_mean"][1]  # m = 6 is another plant
    # with the model changed too (a scenario key), m = 6 is a matched design again
    matched = study.monte_carlo("balance", "paper", runs=3, duration=3.0,
                                overrides={"m": 6.0})
    assert matched["max_lean_mean"] != r["max_lean_mean"][0]


@pytest.mark.parametrize("params, msg", [
    ({"kz": [1.0]}, "unknown parameter"),
    ({"k1": [np.nan]}, "finite"),
    ({"k1": [-1.0]}, "grid point k1=-1"),
])
def test_sweep_rejects(params, msg):
    with pytest.raises(ValueError, match=msg):
        study.sweep("balance", "paper", params, runs_per_point=1, duration=1.0)


def test_sweep_rejects_bad_vary():
    with pytest.raises(ValueError, match="unknown start key"):
        study.sweep("balance", "paper", {}, runs_per_point=1, vary={"q0": (0, 1)}, duration=1)

