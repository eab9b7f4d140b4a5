"""Line tracking (Sec. 6, Prop. 3; Secs. 7.2-7.3): the published laws and the improved one.

What is asserted about the published laws is what they measurably do on the plant of
eq. (18) (see docs/tracking-findings.md), not what Prop. 3 claims.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from gyrover.control import geometry as geo
from gyrover.control import get_controller
from gyrover.control import line as ln
from gyrover.control.position import ImprovedGains
from gyrover.model import lean_acceleration_k
from gyrover.params import Params
from gyrover.sim import simulate_batch
from gyrover.tasks import get_task
from gyrover.tasks.line import line_distance_k

P = Params()
PP = P.as_array()
HALF_PI = np.pi / 2
REF = np.array([0.0, 0.0, 5.0, 0.0])  # the default 5 m line (Sec. 7.3)


def random_starts(n: int, seed: int, goal) -> np.ndarray:
    """Starts at 1-8 m from the goal (the end point), any bearing (so both sides of the
    line, before and beyond its end) and heading, lean within 0.1 rad."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(1.0, 8.0, n)
    b = rng.uniform(-np.pi, np.pi, n)
    s0 = np.zeros((n, 8))
    s0[:, 0] = goal[0] + d * np.cos(b)
    s0[:, 1] = goal[1] + d * np.sin(b)
    s0[:, 2] = rng.uniform(-np.pi, np.pi, n)
    s0[:, 3] = HALF_PI + rng.uniform(-0.1, 0.1, n)
    return s0


# ------------------------------------------------------------------------- gains
def test_paper_gain_constraints():
    ln.PaperLineGains()
    with pytest.raises(ValueError, match="k3 must be > 2"):
        ln.PaperLineGains(k3=1.5)
    with pytest.raises(ValueError, match="k5 must satisfy"):
        ln.PaperLineGains(k5=20.0)  # not below gamma_dot_max
    with pytest.raises(ValueError, match="k5 must satisfy"):
        ln.PaperLineGains(k5=-1.0)
    with pytest.raises(ValueError):
        ln.PaperTanhLineGains(k7=0.0)


def test_paper_law_matches_eqs_25_27_by_hand():
    c = get_controller("line", "paper")
    k3, k5 = 2.5, 5.0
    s = np.array([1.0, -0.4, 0.3, HALF_PI - 0.03, 0.0, 0.0, 0.01, 0.0])
    u = np.zeros(2)
    c.law(0.0, s, PP, c.gain_vector(), REF, np.zeros(1), u)
    q = geo.line_errors(s, (5.0, 0.0))
    S = np.sin(q["phi"] - s[2]) * np.sin(q["phi"] - q["theta"])
    sw = 1.0 if S >= 0 else -1.0
    sig = -0.03 + 0.01
    b = s[3]
    f1 = abs(P.Gm * np.cos(b) + P.Im * np.cos(b) * np.sin(b) * k3**2)
    uk = abs(2 * sig + f1) / (P.Jm * np.sin(b) * k3)
    f2 = k5 * (1.0 if q["p"] * sw >= 0 else 0.0)
    assert u[0] == pytest.approx(-k3 * sw * (1.0 if sig >= 0 else -1.0))
    assert u[1] == pytest.approx(-(f2 + uk) * sw)


def test_eq22_slip_makes_the_lean_diverge_when_f2_is_off():
    """With u_k = |2 sigma + f1| / (J_m sin b k3) as printed, whenever f2 = 0 (the
    Theta term off) and sigma < 0 < f1 - 2|sigma|, the closed loop gives beta'' = 2 sigma:
    sigma' = beta_dot + 2 sigma, unstable. The proof needs (2|sigma| + f1)."""
    c = get_controller("line", "paper")
    # on the line's right, heading across it away from P2 -> p Sgn(S) < 0 -> f2 = 0
    lean, bd = -0.04, -0.01
    s = np.array([2.0, -0.01, -1.2, HALF_PI + lean, 0.0, 0.0, bd, 0.0])
    q = geo.line_errors(s, (5.0, 0.0))
    S = np.sin(q["phi"] - s[2]) * np.sin(q["phi"] - q["theta"])
    assert q["p"] * np.sign(S) < 0
    u = np.zeros(2)
    c.law(0.0, s, PP, c.gain_vector(), REF, np.zeros(1), u)
    bdd = lean_acceleration_k(PP, s[3], u[0], u[1])
    sig = lean + bd
    assert bdd == pytest.approx(2 * sig, rel=1e-9)
    assert bdd < 0 and sig < 0  # pushes the lean further from upright


# ------------------------------------------------------------ numba vs numpy kernels
@pytest.mark.parametrize("name", ["paper", "paper-tanh", "improved"])
def test_kernels_compile_and_match_numpy(name):
    c = get_controller("line", name)
    law, init = c.law, c.init

    @njit
    def run(t, s, pc, g, ref, cs, u):
        init(s, pc, g, ref, cs)
        cs0 = cs.copy()
        law(t, s, pc, g, ref, cs, u)
        return cs0

    rng = np.random.default_rng(8)
    n = 40
    ref = np.array([0.5, -0.2, 4.0, 3.0])
    S = random_starts(n, 4, (4.0, 3.0)).T.copy()
    S[6] = rng.uniform(-0.5, 0.5, n)
    g = c.gain_vector()
    pcb, gb, rb = (np.repeat(a[:, None], n, 1) for a in (PP, g, ref))
    cs = np.zeros((c.n_memory, n))
    c.init(S, pcb, gb, rb, cs)
    cs_after = cs.copy()
    u = np.zeros((2, n))
    c.law(0.1, S, pcb, gb, rb, cs_after, u)
    for i in range(n):
        cs_i, u_i = np.zeros(c.n_memory), np.zeros(2)
        cs0 = run(0.1, np.ascontiguousarray(S[:, i]), PP, g, ref, cs_i, u_i)
        np.testing.assert_allclose(cs0, cs[:, i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(u_i, u[:, i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(cs_i, cs_after[:, i], rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------------ the task
def test_task_spec():
    t = get_task("line")
    assert t.keys == {"line_x2": 5.0, "line_y2": 0.0, "goal_tolerance": 0.05}
    assert t.duration == 40.0
    assert np.hypot(t.start["x0"], t.start["y0"]) < 0.5  # near the origin (Fig. 6)
    ref = t.make_ref({"line_x2": 3.0, "line_y2": 4.0, "goal_tolerance": 0.05})
    np.testing.assert_array_equal(ref, [0.0, 0.0, 3.0, 4.0])
    with pytest.raises(ValueError):
        t.make_ref({"line_x2": 0.0, "line_y2": 0.0})
    s = np.array([0.0, 5.0, 0, HALF_PI, 0, 0, 0, 0])  # 5 m from the line y = 4x/3 ... by hand:
    summ = t.summary(s, ref)
    assert summ["final_distance_to_goal"] == pytest.approx(np.hypot(3.0, 1.0))
    assert summ["final_distance_to_line"] == pytest.approx(3.0)  # |0*4/5 - 5*3/5|
    assert t.distance(s, ref) == pytest.approx(np.hypot(3.0, 1.0))


# --------------------------------------------------------------- the published laws
@pytest.fixture(scope="module")
def paper_runs():
    """Prop. 3 (Sgn/Theta) and its Tanh/Uanh variant from starts near the origin (Fig. 6)."""
    s0 = np.array([[0.0, y, a, HALF_PI + lean, 0, 0, 0, 0]
                   for (y, a) in ((-0.3, 0.0), (0.3, 0.5), (-0.5, 2.0)) for lean in (0.0, 0.05)])
    out = {}
    # Sgn/Theta: the full 40 s; Tanh/Uanh: every leaning start falls within 5 s
    for name, duration in (("paper", 40.0), ("paper-tanh", 5.0)):
        c = get_controller("line", name)
        out[name] = simulate_batch(c, s0, engine="numba", plant_params=PP, ref=REF,
                                   duration=duration,
                                   distance=line_distance_k, record_period=0.01)
    return s0, out


def test_prop3_reaches_the_line_and_stalls_on_it(paper_runs):
    """Measured: Prop. 3 brings the robot onto the line in a few seconds and then slides
    on it (e = 0) with u_gamma chattering about zero: d stops decreasing and the end
    point 5 m away is never reached."""
    s0, out = paper_runs
    r = out["paper"]
    assert np.all(np.isnan(r.time_to_goal))
    tr, t = r.trajectory, r.t
    q = geo.line_error_k(tr[:, :, 1], tr[:, :, 2], tr[:, :, 3], 0.0, 0.0, 5.0, 0.0)
    e, d = q[4], q[5]
    ok = ~r.fell
    assert ok.sum() >= 5
    k5s = np.searchsorted(t, 5.0)
    assert np.all(e[k5s:, ok] < 0.01)  # on the line from t = 5 s on
    assert np.all(d[-1, ok] > 4.9)  # ... but still about 5 m from its end
    assert np.all(np.abs(d[k5s, ok] - d[-1, ok]) < 0.1)
    ug = tr[k5s:, :, 10][:, ok]
    assert np.all(np.abs(ug.mean(axis=0)) < 0.05)  # no net rolling


def test_prop3_around_a_fig6_start_stalls_and_rarely_falls():
    """Measured: around the Fig. 6 start (0, 0.3), heading 0.5 rad, upright, Prop. 3 never
    reaches the end in 40 s (the stall on the line), and falls are rare: the eq. (22) slip
    (see test_eq22_slip_makes_the_lean_diverge_when_f2_is_off) tips a chattering run over
    only now and then, and which runs fall depends on the last bits of the arithmetic (docs/
    tracking-findings.md, F), so this asserts the neighbourhood's statistics, not one run."""
    rng = np.random.default_rng(1)
    n = 32
    s0 = np.zeros((n, 8))
    s0[:, 1] = 0.3 + rng.uniform(-0.02, 0.02, n)
    s0[:, 2] = 0.5 + rng.uniform(-0.02, 0.02, n)
    s0[:, 3] = HALF_PI
    r = simulate_batch(get_controller("line", "paper"), s0, engine="numba", plant_params=PP,
                       ref=REF, duration=40.0, distance=line_distance_k)
    assert np.all(np.isnan(r.time_to_goal))
    assert r.fell.mean() < 0.25
    d_end = np.hypot(r.final_state[~r.fell, 0] - 5.0, r.final_state[~r.fell, 1])
    assert np.all(d_end > 4.5)  # stalled near the foot of the perpendicular, 5 m short


def test_prop3_tanh_stands_still_or_falls(paper_runs):
    """Measured: with Tanh/Uanh (k6 = k7 = 10) a start heading along the line has
    S = sin(phi - alpha) sin(phi - theta) = 0, so u = 0: upright it stays put; leaning, it
    falls (no lean authority). Every leaning start falls within the 5 s simulated."""
    s0, out = paper_runs
    r = out["paper-tanh"]
    leaning = s0[:, 3] != HALF_PI
    assert np.all(r.fell[leaning])
    assert not r.fell[0]
    np.testing.assert_allclose(r.final_state[0, :2], s0[0, :2], atol=1e-12)
    assert np.all(np.isnan(r.time_to_goal))


# ------------------------------------------------------------------ improved law
def test_improved_reaches_the_end_point_from_50_random_starts():
    """DONE criterion: ideal sensing, control_period 1 ms, 50 seeded starts 1-8 m from
    the end point, any heading, both sides, lean within 0.1 rad: within 0.05 m of the end
    point within 40 s, no fall. Six more starts near P1 (as in Fig. 6, 0.3-1 m off the
    line, either side, various headings) must run the last 2 m to P2 on the line."""
    c = get_controller("line", "improved")
    ref = np.array([0.0, 0.0, 4.0, -3.0])  # a 5 m line, not along an axis
    goal = ref[2:]
    phi = np.arctan2(-3.0, 4.0)
    normal = np.array([-np.sin(phi), np.cos(phi)])  # to the left of the line
    near = np.array([[*(off * normal), phi + a, HALF_PI + lean, 0, 0, 0, 0]
                     for off, a, lean in ((0.3, 0.0, 0.05), (-0.3, 0.5, -0.05), (1.0, -1.0, 0.1),
                                          (-1.0, 2.0, 0.0), (0.5, np.pi, -0.1),
                                          (-0.6, -2.5, 0.08))])
    s0 = np.vstack([random_starts(50, 20240602, goal), near])
    r = simulate_batch(c, s0, engine="numba", plant_params=PP, ref=ref, duration=40.0,
                       control_period=1e-3,
                       distance=line_distance_k, goal_tolerance=0.05, record_period=0.05)
    assert not r.fell.any()
    assert np.all(r.time_to_goal <= 40.0), np.flatnonzero(np.isnan(r.time_to_goal))
    assert np.all(r.max_abs_lean_error < 0.4)
    tr, t = r.trajectory, r.t
    q = geo.line_error_k(tr[:, :, 1], tr[:, :, 2], tr[:, :, 3], *ref)
    e, d = q[4], q[5]
    for i in range(len(s0)):
        after = t >= r.time_to_goal[i]
        assert d[after, i].max() < 1.5  # it stays near the end point ...
        assert d[t >= 30.0, i].min() < 0.05  # ... and keeps passing through it
    for i in range(50, len(s0)):
        approach = (t <= r.time_to_goal[i]) & (d[:, i] < 2.0)
        assert np.all(e[approach, i] < 0.05), (i, e[approach, i].max())
    g = ImprovedGains()
    assert np.all(np.abs(tr[:, :, 9]) <= g.alpha_dot_max + 1e-12)
    assert np.all(np.abs(tr[:, :, 10]) <= g.gamma_dot_max + 1e-12)


# ------------------------------------------------------------ planned turns (issue 15)
def test_improved_line_gains_add_turn_planning():
    g = ln.ImprovedLineGains()
    assert g.turn_planning is True
    v = get_controller("line", "improved").gain_vector(g)
    names = list(ln.ImprovedLineGains.model_fields)
    i = ln.GL_TURN_PLANNING
    assert names[i] == "turn_planning"
    assert names[:i] == list(ImprovedGains.model_fields)  # same indices as before
    plan = ln.plan_gains_k(v)
    assert plan == tuple(float(getattr(g, k)) for k in names[i:i + 10])
    off = get_controller("line", "improved").gain_vector(ln.ImprovedLineGains(turn_planning=0))
    assert ln.plan_gains_k(off)[0] == 0.0
    with pytest.raises(ValueError, match="v_turn_min"):
        ln.ImprovedLineGains(v_turn_min=1.0)
    with pytest.raises(ValueError, match="lookahead_min"):
        ln.ImprovedLineGains(lookahead_min=0.7)
    with pytest.raises(ValueError, match="join_zone"):
        ln.ImprovedLineGains(join_zone=0.2)
    with pytest.raises(ValueError):
        ln.ImprovedLineGains(turn_margin=1.5)


def test_planning_off_is_the_position_law_kernel():
    """turn_planning = false gives exactly the improved law without planning: the same
    commands as improved_inputs_k with NO_PLAN (the position law's call)."""
    from gyrover.control.position import NO_PLAN, improved_inputs_k

    c = get_controller("line", "improved")
    g = c.gain_vector(ln.ImprovedLineGains(turn_planning=False))
    S = random_starts(30, 5, (4.0, 3.0)).T.copy()
    ref = np.array([0.5, -0.2, 4.0, 3.0])
    n = S.shape[1]
    gb = np.repeat(g[:, None], n, 1)
    pcb = np.repeat(PP[:, None], n, 1)
    cs = np.zeros((c.n_memory, n))
    c.init(S, pcb, gb, np.repeat(ref[:, None], n, 1), cs)
    u = np.zeros((2, n))
    c.law(0.0, S, pcb, gb, np.repeat(ref[:, None], n, 1), cs.copy(), u)
    ua, ug, _, _ = improved_inputs_k(S, pcb, gb, *ref, cs[0], cs[1], 0.0, NO_PLAN)
    np.testing.assert_array_equal(u[0], ua)
    np.testing.assert_array_equal(u[1], ug)
    on = np.zeros((2, n))
    c.law(0.0, S, pcb, np.repeat(c.gain_vector()[:, None], n, 1),
          np.repeat(ref[:, None], n, 1), cs.copy(), on)
    assert np.any(on[1] != u[1])  # planning changes the speed somewhere


def test_issue_15_example_from_the_command_line(capsys):
    """The issue's run: before the change (turn_planning=0) it reaches the end in 6.4 s but
    is 0.59 m off the line 0.8 m along it; with planned turns it stays within the 0.15 m of
    the issue once a fifth of the line is covered, and reaches the end."""
    import json

    from gyrover.cli import main
    from gyrover.studies.turns import worst_after_fifth

    common = ["run", "line", "--controller", "improved", "--set", "line_x2=0", "--set",
              "line_y2=-4", "--set", "x0=0.4", "--set", "y0=0", "--set", "alpha0=0.5",
              "--json", "--duration", "12"]
    out = {}
    for plan in ("0", "1"):
        import tempfile
        from pathlib import Path

        with tempfile.TemporaryDirectory() as d:
            assert main(common + ["--set", f"turn_planning={plan}", "--out", d]) == 0
            s = json.loads(capsys.readouterr().out)
            tr = np.loadtxt(Path(d) / "trajectory.csv", delimiter=",", skiprows=1)
        ttg = s["time_to_goal"]
        w = worst_after_fifth(tr[:, 0], tr[:, None, 1:3], np.array([ttg]), (0.0, -4.0))[0]
        out[plan] = (ttg, w, s["fell"])
    assert out["0"][0] == pytest.approx(6.44, abs=0.05)
    assert out["0"][1] > 0.5  # the issue's 0.59 m
    assert not out["1"][2] and out["1"][0] is not None and out["1"][0] < 12.0
    assert out["1"][1] <= 0.15


def test_aim_cap_aims_at_the_fixed_point_of_the_line():
    """Planned turns, item 4 (docs/controllers.md): in the joining zone (0.25-1 m off at the
    defaults), where the cap binds and before ``join_fraction L`` along the line, the law
    aims at the point of the line ``join_fraction L - join_reserve`` from P1, whatever the
    robot's along-track position (checked against the bearing to that point, from
    geometry). Where the cap does
    not bind (``a_cap >= lookahead``) the aim is the one without it, bit for bit; on the
    shuttle back through P2 (``sd = -1``) the cap is off."""
    from gyrover.control.position import improved_inputs_k

    g = ln.ImprovedLineGains()
    gv = get_controller("line", "improved").gain_vector(g)
    ref = np.array([0.5, -0.2, 2.5, -0.2])  # a 2 m line along +x
    L = 2.0
    rng = np.random.default_rng(3)
    n = 40
    # along-track from P1, where the cap binds (a_cap < lookahead_min) and is not faded
    u = rng.uniform(g.join_fraction * L - g.join_reserve - g.lookahead_min + 1e-3,
                    g.join_fraction * L, n)
    lat = rng.choice([-1.0, 1.0], n) * rng.uniform(0.3, 0.95, n)  # zone = 1 there
    S = np.zeros((8, n))
    S[0], S[1] = ref[0] + u, ref[1] + lat
    S[2] = rng.uniform(-np.pi, np.pi, n)
    S[3] = np.pi / 2
    gb = np.repeat(gv[:, None], n, 1)
    pcb = np.repeat(PP[:, None], n, 1)
    plan = ln.plan_gains_k(gb)
    ones = np.ones(n)
    _, _, err, _ = improved_inputs_k(S, pcb, gb, *ref, ones, ones, 0.0, plan)
    q = ref[0] + (g.join_fraction * L - g.join_reserve)  # the fixed aim point (q, y1)
    bearing = np.arctan2(ref[1] - S[1], q - S[0])
    np.testing.assert_allclose(geo.wrap_k(err + S[2] - bearing), 0.0, atol=1e-12)
    # a long line: the cap is beyond the lookahead, so the aim is the law's without it
    ref_long = np.array([0.5, -0.2, 10.5, -0.2])
    no_cap = ln.plan_gains_k(np.repeat(get_controller("line", "improved").gain_vector(
        g.model_copy(update={"join_fraction": 0.0}))[:, None], n, 1))
    near = S.copy()
    near[0] = ref[0] + rng.uniform(-0.5, 0.2, n)
    a = improved_inputs_k(near, pcb, gb, *ref_long, ones, ones, 0.0, plan)
    b = improved_inputs_k(near, pcb, gb, *ref_long, ones, ones, 0.0, no_cap)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    # the shuttle (sd = -1): no cap
    a = improved_inputs_k(S, pcb, gb, *ref, -ones, ones, 0.0, plan)
    b = improved_inputs_k(S, pcb, gb, *ref, -ones, ones, 0.0, no_cap)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
