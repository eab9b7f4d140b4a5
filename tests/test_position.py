"""Position control (Sec. 5, Prop. 2; Sec. 7.2): the published laws and the improved one.

What is asserted about the published laws is what they measurably do on the plant of
eq. (18) (see docs/tracking-findings.md), not what Prop. 2 claims.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from gyrover.control import geometry as geo
from gyrover.control import get_controller
from gyrover.control import position as pos
from gyrover.model import lean_acceleration_k
from gyrover.params import Params
from gyrover.sim import simulate_batch
from gyrover.tasks import get_task
from gyrover.tasks.position import position_distance_k

P = Params()
PP = P.as_array()
GOAL = np.array([0.0, 0.0])
HALF_PI = np.pi / 2


def random_starts(n: int, seed: int, goal=(0.0, 0.0)) -> np.ndarray:
    """Starts at 1-8 m from the goal, any bearing and heading, lean within 0.1 rad."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(1.0, 8.0, n)
    b = rng.uniform(-np.pi, np.pi, n)
    s0 = np.zeros((n, 8))
    s0[:, 0] = goal[0] + d * np.cos(b)
    s0[:, 1] = goal[1] + d * np.sin(b)
    s0[:, 2] = rng.uniform(-np.pi, np.pi, n)
    s0[:, 3] = HALF_PI + rng.uniform(-0.1, 0.1, n)
    return s0


# ------------------------------------------------------------- gains and functions
def test_paper_gain_constraints():
    pos.PaperPositionGains()  # defaults are valid
    with pytest.raises(ValueError, match="k3 must be > 2"):
        pos.PaperPositionGains(k3=2.0)
    with pytest.raises(ValueError, match="k4 must satisfy"):
        pos.PaperPositionGains(k3=2.5, k4=1.5)
    with pytest.raises(ValueError, match="k4 must satisfy"):
        pos.PaperPositionGains(k4=0.0)
    with pytest.raises(ValueError, match="alpha_dot_max"):
        pos.PaperPositionGains(k3=4.5)
    with pytest.raises(ValueError):
        pos.PaperTanhPositionGains(k6=0.0)
    with pytest.raises(ValueError, match="v_min"):
        pos.ImprovedGains(v_min=1.0, v_cruise=1.0)
    with pytest.raises(ValueError, match="turn_rate_max"):
        pos.ImprovedGains(turn_rate_max=4.0)


def test_switching_functions_are_the_papers():
    x = np.linspace(-3, 3, 61)
    k6, k7 = 3.7, 1.9
    np.testing.assert_allclose(pos.tanh_k(x, k6), (1 - np.exp(-k6 * x)) / (1 + np.exp(-k6 * x)),
                               atol=1e-14)
    np.testing.assert_allclose(pos.uanh_k(x, k7), 1 / (1 + np.exp(-k7 * x)), atol=1e-14)
    assert pos.sgn_k(0.0) == 1.0 and pos.sgn_k(-1e-300) == -1.0  # eq. (21): Sgn(0) = 1
    assert pos.step_k(0.0) == 1.0 and pos.step_k(-1e-300) == 0.0  # eq. (26)


def test_paper_law_matches_eqs_20_22_by_hand():
    c = get_controller("position", "paper")
    k3, k4 = 2.5, 1.0
    # sigma < 0 with |2 sigma| < f1: there the printed u_k = |2 sigma + f1| / (...) and the
    # corrected (2 |sigma| + f1) / (...) differ, so the test tells them apart
    s = np.array([3.0, 4.0, 0.4, HALF_PI - 0.05, 0.0, 0.0, -0.25, 0.0])
    u = np.zeros(2)
    c.law(0.0, s, PP, c.gain_vector(), GOAL, np.zeros(1), u)
    e, psi = 5.0, np.arctan2(4.0, 3.0) - 0.4
    sig = -0.05 - 0.25
    b = s[3]
    Gm, Im, Jm = P.Gm, P.Im, P.Jm
    f1 = abs(Gm * np.cos(b) + Im * np.cos(b) * np.sin(b) * k3**2)
    assert sig < 0 < f1 - 2 * abs(sig)
    uk = abs(2 * sig + f1) / (Jm * np.sin(b) * k3)
    uk_corrected = (2 * abs(sig) + f1) / (Jm * np.sin(b) * k3)
    assert abs(uk - uk_corrected) > 0.1 * uk
    sc = 1.0 if np.cos(psi) >= 0 else -1.0
    assert u[0] == pytest.approx(-k3 * sc * -1.0)
    assert u[1] == pytest.approx(-(k4 * e + uk) * sc, rel=1e-12)


def test_lean_steering_realises_the_demanded_lean_acceleration():
    rng = np.random.default_rng(3)
    n = 400
    beta = HALF_PI + rng.uniform(-0.4, 0.4, n)
    bd = rng.uniform(-1, 1, n)
    ug = rng.uniform(2.0, 15.0, n) * rng.choice([-1, 1], n)
    ref = rng.uniform(-0.3, 0.3, n)
    wn, zeta = 7.0, 1.0
    pc = PP[:, None]
    ua = pos.lean_steering_k(pc, beta, bd, ug, ref, wn, zeta, 1e9)
    demanded = -wn**2 * (beta - HALF_PI - ref) - 2 * zeta * wn * bd
    got = lean_acceleration_k(pc, beta, ua, ug)
    # where eq. (18) can give the demanded beta'' (the quadratic in ua has a real root)
    a = P.Im * np.cos(beta) * np.sin(beta)
    b = P.Jm * np.sin(beta) * ug
    c = P.Gm * np.cos(beta) + demanded
    real = b * b - 4 * a * c >= 0
    assert real.mean() > 0.8
    np.testing.assert_allclose(got[real], demanded[real], rtol=1e-9, atol=1e-9)
    # elsewhere no steering rate gets closer to the demand than the one chosen
    grid = np.linspace(-60, 60, 24001)[:, None]
    best = np.min(np.abs(lean_acceleration_k(pc, beta, grid, ug) - demanded), axis=0)
    assert np.all(np.abs(got - demanded)[~real] <= best[~real] + 1e-6)
    # and the limit is respected
    ua_lim = pos.lean_steering_k(pc, beta, bd, ug, ref, wn, zeta, 0.5)
    assert np.all(np.abs(ua_lim) <= 0.5)


def test_steady_lean_gives_a_steady_turn():
    ua, ug = 1.5, 6.0
    lean = pos.steady_lean_k(PP, ua, ug)
    # beta'' of eq. (18) vanishes up to the cos(lean) ~ 1 of the I_m term
    bdd = lean_acceleration_k(PP, HALF_PI + lean, ua, ug)
    assert abs(bdd) < 0.05 * P.Gm * abs(np.sin(lean))
    assert lean > 0  # turning left (ua > 0) rolling forward leans beta > pi/2


# ------------------------------------------------------------ numba vs numpy kernels
def _compiled(law, init):
    """One numba-compiled call: init, then one law step (both kernels, scalar form)."""

    @njit
    def run(t, s, pc, g, ref, cs, u):
        init(s, pc, g, ref, cs)
        cs0 = cs.copy()
        law(t, s, pc, g, ref, cs, u)
        return cs0

    return run


@pytest.mark.parametrize("name", ["paper", "paper-tanh", "improved"])
def test_kernels_compile_and_match_numpy(name):
    c = get_controller("position", name)
    rng = np.random.default_rng(5)
    n = 40
    S = random_starts(n, 11).T.copy()
    S[6] = rng.uniform(-0.5, 0.5, n)
    S[5] = rng.uniform(-2, 2, n)
    S[7] = rng.uniform(-5, 5, n)
    ref = np.array([0.7, -0.4])
    g = c.gain_vector()
    pcb, gb, rb = (np.repeat(a[:, None], n, 1) for a in (PP, g, ref))
    cs = np.zeros((c.n_memory, n))
    c.init(S, pcb, gb, rb, cs)
    u = np.zeros((2, n))
    cs_after = cs.copy()
    c.law(0.3, S, pcb, gb, rb, cs_after, u)
    run = _compiled(c.law, c.init)
    for i in range(n):
        cs_i, u_i = np.zeros(c.n_memory), np.zeros(2)
        cs0 = run(0.3, np.ascontiguousarray(S[:, i]), PP, g, ref, cs_i, u_i)
        np.testing.assert_allclose(cs0, cs[:, i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(u_i, u[:, i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(cs_i, cs_after[:, i], rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------------ the task
def test_task_spec():
    t = get_task("position")
    assert t.keys == {"goal_x": 0.0, "goal_y": 0.0, "goal_tolerance": 0.05}
    assert (t.start["x0"], t.start["y0"]) == (3.0, 4.0)  # Sec. 7.2
    assert t.duration == 40.0
    ref = t.make_ref({"goal_x": 1.0, "goal_y": -2.0, "goal_tolerance": 0.05})
    np.testing.assert_array_equal(ref, [1.0, -2.0])
    s = np.array([4.0, 2.0, 0, HALF_PI, 0, 0, 0, 0])
    assert t.distance(s, ref) == pytest.approx(5.0)
    assert t.summary(s, ref) == {"final_distance_to_goal": pytest.approx(5.0)}
    for name in ("paper", "paper-tanh", "improved"):
        assert get_controller("position", name).plant == "velocity"
    assert get_controller("position", "improved").extra["stateful"]


# --------------------------------------------------------------- the published laws
@pytest.fixture(scope="module")
def paper_runs():
    """Prop. 2 (Sgn) and its Tanh variant from (3, 4), three headings, upright and leaning."""
    s0 = np.array([[3.0, 4.0, a, HALF_PI + lean, 0, 0, 0, 0]
                   for a in (0.0, np.pi, -2.2) for lean in (0.0, 0.05)])
    out = {}
    # Sgn: the full 40 s (the claim is about the run length); Tanh: every fall is over
    # within 10 s (asserted below), so 10 s suffice
    for name, duration in (("paper", 40.0), ("paper-tanh", 10.0)):
        c = get_controller("position", name)
        out[name] = simulate_batch(c, s0, engine="numba", plant_params=PP, ref=GOAL,
                                   duration=duration,
                                   distance=position_distance_k, record_period=0.01)
    return s0, out


def test_prop2_slides_on_cos_psi_zero_and_stalls(paper_runs):
    """Measured: Prop. 2 does not fall but does not reach the goal from (3, 4): e stops
    decreasing once cos(psi) = 0 becomes a sliding surface. From an upright start the
    heading does not turn, so e stalls at the closest approach e0 |sin psi0|."""
    s0, out = paper_runs
    r = out["paper"]
    assert not r.fell.any()
    assert np.all(np.isnan(r.time_to_goal))  # never within 0.05 m in 40 s
    fin = np.hypot(r.final_state[:, 0], r.final_state[:, 1])
    assert np.all(fin > 0.06)
    tr, t = r.trajectory, r.t
    e, th, psi = geo.polar_error_k(tr[:, :, 1], tr[:, :, 2], tr[:, :, 3], 0.0, 0.0)
    late = t > 10.0
    # where the plateau is not close to the goal: e hardly moves in the last 30 s (less
    # than 5 cm, against metres still to go), held by sliding on cos(psi) = 0, where
    # e' = R u_gamma cos(psi) = 0. Near the goal the chattering band of psi (of width
    # ~ R |u_gamma| T / e per sample) widens as e -> 0, and one start (heading almost
    # at the goal) is still closing in at 10 s: it stalls at 0.07 m, checked below.
    far = fin > 0.5
    assert far.sum() >= 5
    assert np.all(np.abs(e[np.searchsorted(t, 10.0)] - e[-1])[far] < 0.05)
    sliding = np.mean(np.abs(np.cos(psi[late])) < 0.02, axis=0)
    assert np.all(sliding[far] > 0.9)
    # upright starts: the plateau is the closest approach of the initial heading line
    e0, _, psi0 = geo.polar_error_k(s0[:, 0], s0[:, 1], s0[:, 2], 0.0, 0.0)
    upright = s0[:, 3] == HALF_PI
    np.testing.assert_allclose(fin[upright], (e0 * np.abs(np.sin(psi0)))[upright], atol=0.04)


def test_prop2_tanh_loses_lean_authority(paper_runs):
    """Measured: with Tanh (k6 = 10) every leaning start falls within 10 s, as cos(psi) -> 0:
    u_alpha u_gamma carries Tanh(cos psi)^2 and the lean can no longer be corrected. The
    exactly upright starts keep their (unstable) equilibrium over the 10 s simulated."""
    s0, out = paper_runs
    r = out["paper-tanh"]
    leaning = s0[:, 3] != HALF_PI
    assert np.all(r.fell[leaning])
    assert not r.fell[~leaning].any()
    tr = r.trajectory
    for i in np.flatnonzero(leaning):
        lean = np.abs(tr[:, i, 4] - HALF_PI)
        k = int(np.argmax(lean > 0.2))
        _, _, psi = geo.polar_error_k(tr[k, i, 1], tr[k, i, 2], tr[k, i, 3], 0.0, 0.0)
        assert np.tanh(5.0 * np.cos(psi)) ** 2 < 0.05


# ------------------------------------------------------------------ improved law
def test_improved_reaches_the_goal_from_50_random_starts():
    """DONE criterion: ideal sensing, control_period 1 ms, 50 seeded starts at 1-8 m,
    any heading, lean within 0.1 rad: within 0.05 m of the goal within 40 s, no fall."""
    c = get_controller("position", "improved")
    goal = np.array([0.5, -1.0])
    s0 = random_starts(50, 20240601, goal)
    r = simulate_batch(c, s0, engine="numba", plant_params=PP, ref=goal, duration=40.0,
                       control_period=1e-3,
                       distance=position_distance_k, goal_tolerance=0.05, record_period=0.05)
    assert not r.fell.any()
    assert np.all(r.time_to_goal <= 40.0), np.flatnonzero(np.isnan(r.time_to_goal))
    assert np.all(r.max_abs_lean_error < 0.4)
    tr, t = r.trajectory, r.t
    d = np.hypot(tr[:, :, 1] - goal[0], tr[:, :, 2] - goal[1])
    for i in range(len(s0)):
        after = t >= r.time_to_goal[i]
        assert d[after, i].max() < 1.5  # it stays near the goal ...
        assert d[t >= 30.0, i].min() < 0.05  # ... and keeps passing through it
    # actuator limits
    g = pos.ImprovedGains()
    assert np.all(np.abs(tr[:, :, 9]) <= g.alpha_dot_max + 1e-12)
    assert np.all(np.abs(tr[:, :, 10]) <= g.gamma_dot_max + 1e-12)


# ----------------------------------------------------------- the proof of Prop. 2
def _prop2_closed_loop_lean(n: int, seed: int):
    """Random states under eq. (20) with the corrected u_k (what the proof needs)."""
    rng = np.random.default_rng(seed)
    beta = HALF_PI + rng.uniform(-0.6, 0.6, n)
    bd = rng.uniform(-1.5, 1.5, n)
    e = rng.uniform(1e-6, 5.0, n) * np.where(rng.random(n) < 0.3, 1e-5, 1.0)
    cpsi = rng.uniform(-1, 1, n)
    k3, k4 = 2.5, 1.0
    sig = beta - HALF_PI + bd
    sgn = lambda x: np.where(x >= 0, 1.0, -1.0)  # noqa: E731
    f1 = np.abs(P.Gm * np.cos(beta) + P.Im * np.cos(beta) * np.sin(beta) * k3**2)
    uk = (2 * np.abs(sig) + f1) / (P.Jm * np.sin(beta) * k3)
    ua = -k3 * sgn(cpsi) * sgn(sig)
    ug = -(k4 * e + uk) * sgn(cpsi)
    bdd = lean_acceleration_k(PP[:, None], beta, ua, ug)  # eq. (18), corrected
    v1_dot = (beta - HALF_PI) * bd + sig * (bd + bdd)
    return beta, bd, sig, v1_dot


def test_prop2_v1_dot_bound_is_minus_e2_minus_sigma2_not_the_printed_one():
    beta, bd, sig, v1_dot = _prop2_closed_loop_lean(20000, 11)
    bound = pos.prop2_v1_dot_bound(beta, bd)
    np.testing.assert_allclose(bound, -((beta - HALF_PI) ** 2) - sig**2, rtol=1e-15)
    # the bound the proof can show holds at every state (rounding aside)
    assert np.all(v1_dot <= bound + 1e-12 * (1 + np.abs(bound)))
    # near the goal (k4 e small) V1' reaches it, so the printed, tighter bound
    # -e^2 - beta_dot^2 - sigma^2 is violated wherever beta_dot != 0
    printed = bound - bd**2
    violated = v1_dot > printed + 1e-9
    assert violated.mean() > 0.05
    assert np.all(np.abs(bd[violated]) > 0)


def test_prop2_domain_keeps_the_lean_bound_inside_0_pi_and_the_printed_one_does_not():
    # a start in the printed D, sqrt(e^2 + sigma^2 / 2) < pi/2, whose Lyapunov bound
    # sqrt(2 V1(0)) reaches past pi/2: the proof no longer keeps 0 < beta < pi
    beta0, bd0 = HALF_PI, 2.0
    e0, sig0 = beta0 - HALF_PI, beta0 - HALF_PI + bd0
    assert np.sqrt(e0**2 + sig0**2 / 2) < HALF_PI
    assert not pos.prop2_in_domain(beta0, bd0)
    v0 = pos.prop2_v1(beta0, bd0)
    # the sublevel set {V1 <= V1(0)} that the proof confines the state to holds a fallen lean
    beta_fallen = HALF_PI - np.sqrt(2 * v0)
    assert beta_fallen < 0 and pos.prop2_v1(beta_fallen, HALF_PI - beta_fallen) <= v0
    # every start in the corrected domain has its whole sublevel set within (0, pi)
    rng = np.random.default_rng(5)
    b = HALF_PI + rng.uniform(-1.6, 1.6, 4000)
    d = rng.uniform(-2.5, 2.5, 4000)
    inside = pos.prop2_in_domain(b, d)
    assert 0.1 < inside.mean() < 0.9
    v = pos.prop2_v1(b[inside], d[inside])
    th = np.linspace(0, 2 * np.pi, 73)[:, None]
    # the ellipse V1 = v in (e, sigma): e = sqrt(2 v) cos th, sigma = sqrt(2 v) sin th
    e_on_boundary = np.sqrt(2 * v)[None] * np.cos(th)
    assert np.all(np.abs(e_on_boundary) < HALF_PI)
