"""The simulator: falls, results and CSV, batch = separate runs, a free rolling wheel."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest
from pydantic import BaseModel, ConfigDict

from gyrover import model
from gyrover._jit import kernel, where
from gyrover.control.balance import PAPER, BalanceGains, steady_turn_gamma_dot
from gyrover.control.base import Controller
from gyrover.params import Params
from gyrover.sim import COLUMNS, DEFAULT_BETA_MIN, simulate, simulate_batch

H = math.pi / 2
THIN = Params()
GEN = Params(m=5.0, R=0.2, Ix=0.06, Iz=0.078, g=9.81)
# sampled runs through simulate() on the reference numpy engine, where the API has a choice
NUMPY = {"engine": "numpy"} if "engine" in inspect.signature(simulate).parameters else {}


class NoGains(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


def _zero_law(t, s, pc, g, ref, cs, u):
    u[0] = 0.0 * s[0]
    u[1] = 0.0 * s[0]


@kernel
def _nan_law(t, s, pc, g, ref, cs, u):
    # NaN for a spinning wheel (gamma_dot > 5 rad/s), else no torque
    u[0] = where(s[7] > 5.0, np.nan, 0.0) + 0.0 * s[0]
    u[1] = 0.0 * s[0]


@kernel
def _no_init(s, pc, g, ref, cs):
    cs[0] = 0.0 * s[0]


#: No control at all: the torque plant left to itself (not registered).
ZERO = Controller(task="test", name="zero", plant="torque", gains=NoGains, law=_zero_law,
                  init=_no_init)
NAN = Controller(task="test", name="nan", plant="torque", gains=NoGains, law=_nan_law,
                 init=_no_init)


def _state(beta, ad=0.0, bd=0.0, gd=0.0, x=0.0, y=0.0, alpha=0.0):
    return np.array([x, y, alpha, beta, 0.0, ad, bd, gd])


# ------------------------------------------------------------------------- falls
@pytest.mark.parametrize("lean", [+0.1, -0.1])
def test_fall_detected_continuous(lean):
    """No control, not rolling, leaning: it falls; the run stops at the threshold."""
    r = simulate(ZERO, _state(H + lean), plant_params=THIN, duration=10.0, control_period=0)
    assert r.fell
    assert r.t_fall is not None and 0.0 < r.t_fall < 10.0
    assert r.t[-1] == pytest.approx(r.t_fall)
    threshold = DEFAULT_BETA_MIN if lean < 0 else math.pi - DEFAULT_BETA_MIN
    assert r["beta"][-1] == pytest.approx(threshold, abs=1e-9)
    assert np.all((r["beta"] >= DEFAULT_BETA_MIN - 1e-9)
                  & (r["beta"] <= math.pi - DEFAULT_BETA_MIN + 1e-9))
    # the fall is monotone away from upright
    assert np.all(np.diff(np.abs(r["beta"] - H)) >= -1e-12)


def test_fall_detected_sampled_and_custom_threshold():
    """The sampled engine reports the same fall, at a control sample just after it, with the
    last state inside the range; beta_min is honoured."""
    s0 = _state(H + 0.1)
    rc = simulate(ZERO, s0, plant_params=THIN, duration=5.0, control_period=0, beta_min=0.5)
    rs = simulate(ZERO, s0, plant_params=THIN, duration=5.0, control_period=1e-3, beta_min=0.5,
                  **NUMPY)
    assert rc.fell and rs.fell
    assert rc["beta"][-1] == pytest.approx(math.pi - 0.5, abs=1e-9)
    assert 0.0 <= rs.t_fall - rc.t_fall <= 2e-3
    assert rs.t_fall == pytest.approx(round(rs.t_fall / 1e-3) * 1e-3, abs=1e-12)
    beta_end = rs["beta"][-1]
    assert beta_end < math.pi - 0.5 and beta_end == pytest.approx(math.pi - 0.5, abs=0.02)


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_non_finite_state_ends_the_run_but_is_not_a_fall(engine):
    """A law that returns NaN makes the state non-finite after one period: the run ends
    there with reason non_finite (issue 10), keeps its last finite state, and is not
    counted as a fall; an upright run next to it is unaffected."""
    s0 = np.stack([_state(H, gd=10.0), _state(H)])  # NaN law for run 0 only (_nan_law)
    b = simulate_batch(NAN, s0, engine=engine, plant_params=THIN.as_array(), duration=0.1,
                       control_period=1e-3)
    assert list(b.reason) == ["non_finite", "duration"]
    assert not b.fell[0] and np.isnan(b.t_fall[0])
    assert b.t_end[0] == pytest.approx(1e-3) and b.t_end[1] == pytest.approx(0.1)
    assert np.all(np.isfinite(b.final_state))
    np.testing.assert_array_equal(b.final_state[0, :8], s0[0])


def test_balanced_run_does_not_fall():
    s0 = _state(H + 0.1, ad=0.5, gd=steady_turn_gamma_dot(THIN, H + 0.1, 0.5))
    r = simulate(PAPER, s0, plant_params=THIN, duration=3.0, control_period=0)
    assert not r.fell and r.t_fall is None


# ------------------------------------------------------------------ Result and CSV
def test_result_columns_and_access():
    s0 = _state(H + 0.1, ad=0.5, gd=steady_turn_gamma_dot(THIN, H + 0.1, 0.5), x=1.0, y=-2.0)
    r = simulate(PAPER, s0, plant_params=THIN, duration=1.0, control_period=0,
                 record_period=0.01)
    assert r.columns == COLUMNS == ("t", "x", "y", "alpha", "beta", "gamma", "alpha_dot",
                                    "beta_dot", "gamma_dot", "u1", "u2")
    assert r.data.shape == (101, len(COLUMNS))
    np.testing.assert_allclose(r.t, np.linspace(0, 1, 101), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(r["t"], r.t)
    np.testing.assert_array_equal(r.data[0, 1:9], s0)
    for i, name in enumerate(COLUMNS):
        np.testing.assert_array_equal(r[name], r.data[:, i])
    assert r.final_state == {n: r.data[-1, 1 + i] for i, n in enumerate(model.STATE_NAMES)}
    with pytest.raises(KeyError):
        r["lean"]
    # the recorded input is the law's torque at that state
    u = np.zeros(2)
    cs = np.ones(1)
    PAPER.law(0.5, r.data[50, 1:9], THIN.as_array(), PAPER.gain_vector(), np.zeros(1), cs, u)
    np.testing.assert_allclose(r.data[50, 9:11], u, rtol=1e-13)


@pytest.mark.parametrize("period", [0.0, 1e-3])
def test_csv_round_trip_full_precision(tmp_path, period):
    s0 = _state(H + 0.1, ad=0.5, gd=steady_turn_gamma_dot(THIN, H + 0.1, 0.5) + 0.3)
    r = simulate(PAPER, s0, plant_params=THIN, duration=0.5, control_period=period, **NUMPY)
    path = tmp_path / "run.csv"
    r.to_csv(path)
    header = path.read_text().splitlines()[0]
    assert header == ",".join(COLUMNS)
    back = np.loadtxt(path, delimiter=",", skiprows=1)
    assert back.shape == r.data.shape
    np.testing.assert_array_equal(back, r.data)  # bit for bit


# ------------------------------------------------------------ batch vs single runs
def test_batch_equals_separate_runs():
    """simulate_batch with N runs (own start, plant parameters and gains each) gives the same
    final states as N separate simulate() calls (sampled, same engine)."""
    starts = np.array([
        _state(H + 0.1, ad=0.5, gd=steady_turn_gamma_dot(THIN, H + 0.1, 0.5)),
        _state(H - 0.2, ad=-0.8, bd=0.1, gd=steady_turn_gamma_dot(GEN, H - 0.2, -0.8)),
        _state(H + 0.05, ad=1.0, bd=-0.1, gd=2.0, x=3.0, y=4.0, alpha=1.0),
    ])
    plant = [THIN, GEN, THIN.replace(m=8.0)]
    gains = [BalanceGains(), BalanceGains(k1=2.0), BalanceGains(k1=0.5, k2=3.0)]
    b = simulate_batch(PAPER, starts, plant_params=np.array([p.as_array() for p in plant]),
                       gains=np.array([PAPER.gain_vector(g) for g in gains]), duration=1.0,
                       control_period=1e-3)
    assert not b.fell.any()
    bit_equal = True
    for i in range(3):
        r = simulate(PAPER, starts[i], plant_params=plant[i], gains=gains[i], duration=1.0,
                     control_period=1e-3, **NUMPY)
        single = np.array([r.final_state[n] for n in model.STATE_NAMES])
        np.testing.assert_allclose(b.final_state[i], single, rtol=1e-12, atol=1e-12)
        bit_equal &= bool(np.array_equal(b.final_state[i], single))
    print("batch vs separate runs bit-equal:", bit_equal)
    # the runs really differ from each other (the batch is not one run copied)
    assert np.min(np.abs(np.diff(b.final_state[:, 3]))) > 1e-6


# --------------------------------------------------------- free rolling wheel
def _critical_rate(p: Params) -> float:
    """Upright straight rolling of a free disk is stable for gamma_dot^2 >
    m g R Ix / (Iz (Iz + m R^2)) (linearisation of eq. 1 about beta = pi/2, alpha_dot = 0;
    for the thin disk this is the classical v^2 > g R / 3)."""
    return math.sqrt(p.m * p.g * p.R * p.Ix / (p.Iz * (p.Iz + p.m * p.R**2)))


def test_critical_rate_thin_disk_classical():
    p = THIN
    assert _critical_rate(p) == pytest.approx(math.sqrt(p.g / (3 * p.R)), rel=1e-12)


@pytest.mark.parametrize("p", [THIN, GEN], ids=["thin", "general"])
def test_fast_rolling_wheel_stays_up(p):
    """Torque-free, upright, nudged sideways (beta_dot(0) = 0.05), rolling at 3x the critical
    rate: it stays up and wobbles with the amplitude and frequency of the linearisation."""
    wc = _critical_rate(p)
    W = 3.0 * wc
    r = simulate(ZERO, _state(H, bd=0.05, gd=W), plant_params=p, duration=10.0,
                 control_period=0, record_period=0.002)
    assert not r.fell
    e = r["beta"] - H
    J, M22 = p.Iz + p.m * p.R**2, p.Ix + p.m * p.R**2
    omega = math.sqrt((J * p.Iz * W**2 / p.Ix - p.m * p.g * p.R) / M22)
    amp = 0.05 / omega
    assert np.max(np.abs(e)) == pytest.approx(amp, rel=0.05)
    # wobble frequency from the upward zero crossings of e(t)
    up = np.flatnonzero((e[:-1] < 0) & (e[1:] >= 0))
    period = np.mean(np.diff(r.t[up]))
    assert 2 * math.pi / period == pytest.approx(omega, rel=0.02)
    # steering follows the lean gyroscopically: alpha_dot ~ (Iz W / Ix) e
    np.testing.assert_allclose(r["alpha_dot"], p.Iz * W / p.Ix * e, rtol=0,
                               atol=0.05 * p.Iz * W / p.Ix * amp)


@pytest.mark.parametrize("p", [THIN, GEN], ids=["thin", "general"])
def test_critical_rate_separates_stable_from_unstable(p):
    """Slightly above the critical rate (1.1x) the lean excursion over 20 s is small and
    proportional to the nudge (linearly stable); slightly below (0.9x) the lean departs far
    from upright (> 0.3 rad) whatever the size of the nudge (unstable). Torque-free, the
    slow wheel does not necessarily hit the ground: the free rolling disk keeps two more
    integrals besides energy and settles into a large wobble."""
    wc = _critical_rate(p)
    exc = {}
    for f in (1.1, 0.9):
        for bd in (0.01, 0.05):
            r = simulate(ZERO, _state(H, bd=bd, gd=f * wc), plant_params=p, duration=20.0,
                         control_period=0, record_period=0.05)
            exc[f, bd] = np.max(np.abs(r["beta"] - H))
    print({k: round(v, 4) for k, v in exc.items()})
    assert exc[1.1, 0.05] < 0.03
    assert exc[1.1, 0.05] / exc[1.1, 0.01] == pytest.approx(5.0, rel=0.05)
    assert exc[0.9, 0.01] > 0.3 and exc[0.9, 0.05] > 0.3
    assert exc[0.9, 0.05] / exc[0.9, 0.01] == pytest.approx(1.0, rel=0.05)


def test_steps_taken_counts_each_run_to_its_end():
    """A non-finite run ends after one period, an upright one at the duration: the study's
    step count (trajectory-steps per second in every study summary) follows t_end."""
    from gyrover.studies.batch import steps_taken

    s0 = np.stack([_state(H, gd=10.0), _state(H)])
    b = simulate_batch(NAN, s0, engine="numpy", plant_params=THIN.as_array(), duration=0.1,
                       control_period=1e-3)
    assert steps_taken(b, 0.1, 1e-3) == 1 + 100
