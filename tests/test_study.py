"""Studies over batches: ROA maps against D, tracking maps, sweeps, their CLI and bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gyrover import Params, study
from gyrover.cli import main
from gyrover.control import get_controller
from gyrover.control.balance import in_domain_D, steady_turn_gamma_dot
from gyrover.model import lean_acceleration
from gyrover.sim import simulate

P = Params()
SMALL_BALANCE = dict(beta0_offset=np.linspace(-1.0, 1.0, 5), beta_dot0=np.linspace(-1.5, 1.5, 5),
                     alpha_dot0=[-1.0, 0.0, 0.6], duration=6.0)


@pytest.fixture(scope="module")
def roa_b():
    return study.roa_balance(**SMALL_BALANCE)


# ----------------------------------------------------------------------- parsing
@pytest.mark.parametrize("spec, expect", [
    ("2.5:6:15", np.linspace(2.5, 6, 15)), ("3", [3.0]), ("1,2,4", [1.0, 2.0, 4.0]),
    ("-1:1:3", [-1.0, 0.0, 1.0]), ("2:2:1", [2.0]),
])
def test_parse_grid(spec, expect):
    np.testing.assert_allclose(study.parse_grid(spec), expect)


@pytest.mark.parametrize("spec", ["2:1:x", "1:2", "1:2:0", "3:1:4", "nan", "1:inf:3", "",
                                  "a,b", "1:2:3:4", "1:2:1"])
def test_parse_grid_rejects(spec):
    with pytest.raises(ValueError):
        study.parse_grid(spec, "k3")


def test_parse_interval_and_assignment():
    assert study.parse_interval("-1:2") == (-1.0, 2.0)
    assert study.parse_interval("0.5") == (0.5, 0.5)
    assert study.parse_assignment("k3 = 2:3:4") == ("k3", "2:3:4")
    for bad in ("2:1", "x:1", "1:2:3"):
        with pytest.raises(ValueError):
            study.parse_interval(bad)
    for bad in ("k3", "=1"):
        with pytest.raises(ValueError):
            study.parse_assignment(bad)


# ------------------------------------------------------------ vectorised helpers
def test_domain_and_steady_turn_batch_equal_one_at_a_time():
    # one implementation (gyrover.control.balance) for a batch and for one start: the
    # same operations elementwise, so the same bits
    rng = np.random.default_rng(5)
    b0 = math.pi / 2 + rng.uniform(-1.2, 1.2, 40)
    ad = rng.choice([-1, 1], 40) * rng.uniform(0.1, 2, 40)
    bd = rng.uniform(-2, 2, 40)
    gd = rng.uniform(-10, 10, 40)
    sg, inside = in_domain_D(P, b0, ad, bd, gd)
    assert 0 < inside.sum() < 40
    for i in range(40):
        s1, in1 = in_domain_D(P, b0[i], ad[i], bd[i], gd[i])
        assert sg[i] == s1 and inside[i] == in1 and isinstance(in1, bool)
    gv = steady_turn_gamma_dot(P, b0, ad)
    for i in range(40):
        assert gv[i] == steady_turn_gamma_dot(P, b0[i], ad[i])
    # the steady turn makes beta_ddot(0) vanish (eq. 15)
    assert np.max(np.abs(lean_acceleration(P, b0, ad, gv))) < 1e-12
    assert steady_turn_gamma_dot(P, math.pi / 2, 0.0) == 0.0
    assert np.isnan(steady_turn_gamma_dot(P, np.array([1.4]), np.array([0.0])))[0]
    with pytest.raises(ValueError, match="no steady turn"):
        steady_turn_gamma_dot(P, 1.4, 0.0)


# ------------------------------------------------------------------- balance ROA
def test_roa_balance_maps_and_summary(roa_b):
    r = roa_b
    A, Bd, Ad = (r["axes"][k] for k in ("beta0_offset", "beta_dot0", "alpha_dot0"))
    assert 0.0 not in Ad and Ad.size == 2  # alpha_dot0 = 0 dropped
    for k in ("converged", "fell", "in_D", "sigma", "final_lean_error", "gamma_dot0"):
        assert r[k].shape == (5, 5, 2)
    # D membership is the scalar in_domain_D at every grid point
    for i, j, k in np.ndindex(r["in_D"].shape):
        _, inside = in_domain_D(P, math.pi / 2 + A[i], Ad[k], Bd[j], r["gamma_dot0"][i, j, k])
        assert r["in_D"][i, j, k] == inside
    s = r["summary"]
    conv, inD = r["converged"], r["in_D"]
    assert s["n_runs"] == 50 and s["n_in_D"] == inD.sum()
    assert s["fraction_of_D_converged"] == pytest.approx((conv & inD).sum() / inD.sum())
    assert s["n_converged_outside_D"] == (conv & ~inD).sum()
    assert s["n_in_D_not_converged"] == (inD & ~conv).sum()
    # the criterion as stated
    np.testing.assert_array_equal(conv, ~r["fell"] & (np.abs(r["final_lean_error"]) < 0.02))
    # upright start at rest converges; D is sufficient only: some starts outside converge
    assert conv[2, 2].all() and inD[2, 2].all()
    assert s["n_converged_outside_D"] > 0
    assert s["n_in_D_closed_form_reaches_beta_min"] is not None
    by_ad = s["fraction_of_D_converged_by_alpha_dot0"]
    assert len(by_ad) == 2
    for k, (key, v) in enumerate(by_ad.items()):
        assert float(key) == pytest.approx(Ad[k])
        m = inD[..., k]
        assert v == pytest.approx((conv[..., k] & m).sum() / m.sum())


def test_roa_balance_equals_single_runs(roa_b):
    c = get_controller("balance", "paper")
    A, Bd, Ad = (roa_b["axes"][k] for k in ("beta0_offset", "beta_dot0", "alpha_dot0"))
    for i, j, k in [(2, 2, 0), (1, 3, 1), (4, 0, 0)]:
        s0 = [0, 0, 0, math.pi / 2 + A[i], 0, Ad[k], Bd[j], roa_b["gamma_dot0"][i, j, k]]
        res = simulate(c, s0, plant_params=P, duration=6.0, record_period=0.5)
        assert res.fell == roa_b["fell"][i, j, k]
        np.testing.assert_allclose(res["beta"][-1] - math.pi / 2,
                                   roa_b["final_lean_error"][i, j, k], rtol=1e-12, atol=1e-12)


def test_roa_balance_does_not_depend_on_chunking(roa_b):
    r = study.roa_balance(**SMALL_BALANCE, chunk_size=7)
    for k in ("converged", "fell", "final_lean_error"):
        np.testing.assert_array_equal(r[k], roa_b[k])


def test_roa_balance_figure(roa_b, tmp_path):
    p = study.roa_balance_figure(roa_b, tmp_path / "roa.png")
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_roa_balance_rejects_bad_grid():
    with pytest.raises(ValueError):
        study.roa_balance(beta0_offset=[2.0], beta_dot0=[0.0], alpha_dot0=[1.0])
    with pytest.raises(ValueError):
        study.roa_balance(beta0_offset=[0.1], beta_dot0=[0.0], alpha_dot0=[0.0])


# ------------------------------------------------------------------ tracking maps
def test_roa_tracking_position(tmp_path):
    r = study.roa_tracking("position", "improved", x0=[-3.0, 0.0, 3.0], y0=[-2.0, 2.0],
                           alpha0=[0.0, 2.0], duration=12.0)
    assert r["success"].shape == (3, 2, 2)
    ok = r["success"]
    np.testing.assert_array_equal(ok, ~r["fell"] & np.isfinite(r["time_to_goal"]))
    s = r["summary"]
    assert s["n_runs"] == 12 and s["success_rate"] == pytest.approx(ok.mean())
    assert ok.any()  # the improved law reaches the goal from a few metres
    assert study.roa_tracking_figure(r, tmp_path / "p.png").exists()


def test_roa_tracking_stop_at_goal_same_map_fewer_steps():
    kw = dict(x0=[-3.0, 0.0, 3.0], y0=[-2.0, 2.0], alpha0=[0.0, 2.0], duration=12.0)
    full = study.roa_tracking("position", "improved", **kw)
    st = study.roa_tracking("position", "improved", stop_at_goal=True, **kw)
    # the improved law does not fall after reaching the goal: the same map either way
    np.testing.assert_array_equal(st["success"], full["success"])
    np.testing.assert_array_equal(st["time_to_goal"], full["time_to_goal"])
    assert st["summary"]["stop_at_goal"] and not full["summary"]["stop_at_goal"]
    assert "runs end at the goal" in st["summary"]["criterion"]
    # the steps actually simulated: the successful runs stopped at their goal sample
    ttg = full["time_to_goal"][full["success"]]
    n_nominal = 12 * 12_000
    steps_full = full["summary"]["trajectory_steps_per_s"] * full["summary"]["wall_time_s"]
    steps_st = st["summary"]["trajectory_steps_per_s"] * st["summary"]["wall_time_s"]
    assert steps_full == pytest.approx(n_nominal)
    assert steps_st == pytest.approx(n_nominal - np.sum(12_000 - np.round(ttg / 1e-3)))


def test_roa_tracking_rejects_balance():
    with pytest.raises(ValueError):
        study.roa_tracking("balance", "paper")


# ------------------------------------------------------------------------ sweeps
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
    assert study.sweep_figure(r, tmp_path / "s.png").exists()


def test_sweep_starts_within_ranges():
    sc = study.load_scenario("position", "paper")
    s0 = study._draw_starts(sc, {"x0": (1.0, 2.0), "alpha0": (-0.5, 0.5)}, 200, 3)
    assert (s0[:, 0] >= 1).all() and (s0[:, 0] <= 2).all()
    assert (np.abs(s0[:, 2]) <= 0.5).all() and np.ptp(s0[:, 0]) > 0.5
    np.testing.assert_array_equal(s0[:50], study._draw_starts(sc, {"x0": (1.0, 2.0),
                                                                   "alpha0": (-0.5, 0.5)}, 50, 3))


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


# ---------------------------------------------------------------------------- CLI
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
