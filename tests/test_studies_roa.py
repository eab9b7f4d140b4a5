"""gyrover.studies.roa: balance maps against Prop. 1's D, tracking maps, their figures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrover import Params
from gyrover.control import get_controller
from gyrover.control.balance import in_domain_D, steady_turn_gamma_dot
from gyrover.model import lean_acceleration
from gyrover.sim import simulate
from gyrover.studies import figures
from gyrover.studies import roa as study

P = Params()
SMALL_BALANCE = dict(beta0_offset=np.linspace(-1.0, 1.0, 5), beta_dot0=np.linspace(-1.5, 1.5, 5),
                     alpha_dot0=[-1.0, 0.0, 0.6], duration=6.0)


@pytest.fixture(scope="module")
def roa_b():
    return study.roa_balance(**SMALL_BALANCE)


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
    p = figures.roa_balance_figure(roa_b, tmp_path / "roa.png")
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
    assert figures.roa_tracking_figure(r, tmp_path / "p.png").exists()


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

