"""Routes (Sec. 6, Fig. 5): chained line-tracking segments along a polyline of waypoints."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from gyrover.control import get_controller
from gyrover.control import route as rt
from gyrover.params import Params
from gyrover.sim import simulate_batch
from gyrover.tasks import get_task
from gyrover.tasks.route import route_distance_k

P = Params()
PP = P.as_array()
HALF_PI = np.pi / 2
#: right-angle routes: the default (3 segments, two left turns), a staircase (4 segments,
#: alternating turns) and a square wave (5 segments, both turn directions)
ROUTES = ("0,0; 4,0; 4,4; 0,4", "0,0; 3,0; 3,3; 6,3; 6,6", "0,0; 2,0; 2,-2; 4,-2; 4,0; 6,0")
STARTS = np.array([[0.0, -0.3, 0.0, HALF_PI, 0, 0, 0, 0],
                   [0.0, 0.3, 0.3, HALF_PI + 0.05, 0, 0, 0, 0],
                   [-0.5, 0.2, -0.5, HALF_PI - 0.05, 0, 0, 0, 0]])


# ------------------------------------------------------------------------ reference
def test_route_ref_layout_and_round_trip():
    w = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])
    ref = rt.route_ref(w)
    assert ref.shape == (rt.REF_LEN,)
    assert ref[0] == 4.0
    np.testing.assert_array_equal(ref[1:3], [0.0, 4.0])  # the last waypoint, repeated
    np.testing.assert_array_equal(ref[3:11], w.ravel())
    pad = np.tile(w[-1], (rt.MAX_WAYPOINTS - 4, 1))
    np.testing.assert_array_equal(ref[11:rt.RF_REST0].reshape(-1, 2), pad)
    # the path length after each segment's end: 8 m, 4 m, then 0 from the last one on
    rest = np.zeros(rt.MAX_WAYPOINTS - 1)
    rest[:2] = [8.0, 4.0]
    np.testing.assert_array_equal(ref[rt.RF_REST0:], rest)
    np.testing.assert_array_equal(rt.waypoints_of(ref), w)
    np.testing.assert_array_equal(rt.parse_waypoints("0,0 4,0 4,4 0,4"), w)
    np.testing.assert_array_equal(rt.parse_waypoints("0,0; 4, 0;4,4 ;0,4"), w)


@pytest.mark.parametrize("bad", [
    "0,0", "0,0 1,1 1,1", "0,0 1", "0,0 a,1", " ".join(f"{i},0" for i in range(17)),
    "0,0 nan,1", "0,0,1 2,2",
])
def test_route_ref_rejects_bad_waypoints(bad):
    with pytest.raises(ValueError):
        rt.route_ref(rt.parse_waypoints(bad))


def test_the_rest_of_the_route_is_the_sum_of_the_segments_after():
    # against numpy's hypot and sums, on a random route of the largest size
    w = np.random.default_rng(4).uniform(-5, 5, (rt.MAX_WAYPOINTS, 2))
    ref = rt.route_ref(w)
    lengths = np.hypot(*np.diff(w, axis=0).T)
    want = [lengths[j + 1:].sum() for j in range(rt.MAX_WAYPOINTS - 1)]
    np.testing.assert_allclose(ref[rt.RF_REST0:], want, rtol=1e-14, atol=1e-14)
    # the law reads its segment's entry exactly
    seg = np.arange(rt.MAX_WAYPOINTS - 1.0)
    rest = rt._segment_k(ref[:, None], seg)[4]
    np.testing.assert_array_equal(rest, ref[rt.RF_REST0:])


def test_segment_selection():
    w = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [1.0, 7.0]])
    ref = rt.route_ref(w)
    seg = np.array([0.0, 1.0, 2.0])
    x1, y1, x2, y2, rest, last = rt._segment_k(ref[:, None], seg)
    np.testing.assert_array_equal(np.column_stack([x1, y1]), w[:3])
    np.testing.assert_array_equal(np.column_stack([x2, y2]), w[1:])
    np.testing.assert_allclose(rest, [3.0 + 5.0, 5.0, 0.0])
    np.testing.assert_array_equal(last, [False, False, True])


def test_distance_to_polyline():
    w = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
    assert rt.distance_to_polyline((2.0, -1.0), w) == pytest.approx(1.0)
    assert rt.distance_to_polyline((5.0, 2.0), w) == pytest.approx(1.0)
    assert rt.distance_to_polyline((-3.0, -4.0), w) == pytest.approx(5.0)


def test_task_spec():
    t = get_task("route")
    assert t.duration == 40.0
    ref = t.make_ref(dict(t.keys))
    W = rt.waypoints_of(ref)
    assert len(W) - 1 >= 3  # at least three segments ...
    seg = np.diff(W, axis=0)
    dots = np.einsum("ij,ij->i", seg[:-1], seg[1:])
    np.testing.assert_allclose(dots, 0.0)  # ... joined at right angles
    assert np.hypot(t.start["x0"] - W[0, 0], t.start["y0"] - W[0, 1]) < 0.5
    s = np.array([1.0, 5.0, 0, HALF_PI, 0, 0, 0, 0])
    summ = t.summary(s, ref)
    assert summ["final_distance_to_goal"] == pytest.approx(np.hypot(1.0, 1.0))
    assert summ["final_distance_to_route"] == pytest.approx(1.0)
    np.testing.assert_array_equal(t.make_ref({"waypoints": "1,1 2,2"})[:3], [2.0, 2.0, 2.0])


# ------------------------------------------------------------ numba vs numpy kernels
@pytest.mark.parametrize("name", ["improved", "paper"])
def test_kernels_compile_and_match_numpy(name):
    c = get_controller("route", name)
    law, init = c.law, c.init

    @njit
    def run(t, s, pc, g, ref, cs, seg, u):
        init(s, pc, g, ref, cs)
        cs0 = cs.copy()
        cs[0] = seg
        law(t, s, pc, g, ref, cs, u)
        return cs0

    rng = np.random.default_rng(2)
    n = 30
    ref = rt.route_ref(rt.parse_waypoints(ROUTES[2]))
    S = np.zeros((8, n))
    S[0], S[1] = rng.uniform(-1, 7, n), rng.uniform(-3, 1, n)
    S[2], S[3], S[6] = rng.uniform(-3, 3, n), HALF_PI + rng.uniform(-0.1, 0.1, n), 0.1
    seg = rng.integers(0, 5, n).astype(float)
    g = c.gain_vector()
    pcb, gb, rb = (np.repeat(a[:, None], n, 1) for a in (PP, g, ref))
    cs = np.zeros((c.n_memory, n))
    c.init(S, pcb, gb, rb, cs)
    cs_after = cs.copy()
    cs_after[0] = seg
    u = np.zeros((2, n))
    c.law(0.2, S, pcb, gb, rb, cs_after, u)
    for i in range(n):
        cs_i, u_i = np.zeros(c.n_memory), np.zeros(2)
        cs0 = run(0.2, np.ascontiguousarray(S[:, i]), PP, g, ref, cs_i, seg[i], u_i)
        np.testing.assert_allclose(cs0, cs[:, i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(u_i, u[:, i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(cs_i, cs_after[:, i], rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------ improved route
def test_improved_route_follows_right_angle_routes_to_their_last_point():
    """Three routes of 3-5 segments with right-angle turns: each is followed through its
    waypoints in order to its last point (within 0.05 m) within 40 s, without falling,
    never further than 0.8 m from the polyline (the corners are overshot by the turning
    radius) once on it."""
    c = get_controller("route", "improved")
    refs = np.array([rt.route_ref(rt.parse_waypoints(w)) for w in ROUTES])
    r = simulate_batch(c, STARTS, engine="numba", plant_params=PP, ref=refs, duration=40.0,
                       control_period=1e-3, distance=route_distance_k, goal_tolerance=0.05,
                       record_period=0.01)
    assert not r.fell.any()
    assert np.all(r.time_to_goal <= 40.0)
    tr, t = r.trajectory, r.t
    for i in range(len(ROUTES)):
        W = rt.waypoints_of(refs[i])
        xy = tr[:, i, 1:3]
        upto = t <= r.time_to_goal[i]
        times = []
        for p in W[1:]:
            d = np.hypot(xy[upto, 0] - p[0], xy[upto, 1] - p[1])
            assert d.min() < 0.1
            times.append(t[upto][np.argmin(d)])
        assert np.all(np.diff(times) > 0)  # in order
        dev = np.array([rt.distance_to_polyline(p, W) for p in xy[upto & (t > 3.0)]])
        assert dev.max() < 0.8


# --------------------------------------------------------------------- paper route
def test_paper_route_stalls_on_its_first_segment():
    """Measured: Prop. 3 per segment inherits the stall of the line law: on the first
    segment's line within a few seconds, and no progress towards its end point."""
    c = get_controller("route", "paper")
    ref = rt.route_ref(rt.parse_waypoints(ROUTES[0]))
    r = simulate_batch(c, STARTS[:2], engine="numba", plant_params=PP, ref=ref, duration=8.0,
                       distance=route_distance_k, record_period=0.05)
    tr, t = r.trajectory, r.t
    late = t > 4.0
    assert not r.fell.any()  # it stalls standing up: the checks below see every run
    assert np.all(np.abs(tr[late][:, ~r.fell, 2]) < 0.02)  # on the line y = 0
    assert np.all(np.abs(tr[late][:, ~r.fell, 1]) < 0.2)  # but still at x ~ 0, 4 m short
    assert np.all(np.isnan(r.time_to_goal))
