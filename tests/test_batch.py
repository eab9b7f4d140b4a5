"""The compiled batched engine executes the same kernels as the numpy reference engine."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrover import Params
from gyrover._rng import seed_for
from gyrover.control import get_controller, list_controllers
from gyrover.control.balance import steady_turn_gamma_dot
from gyrover.hardware import Realism, build_robot
from gyrover.scenario import load_scenario
from gyrover.sim import simulate, simulate_batch

P = Params()
FIELDS = ("final_state", "fell", "t_fall", "max_abs_lean_error", "min_distance",
          "time_to_goal", "final_input", "reason", "t_end")


def starts(task: str, n: int, rng: np.random.Generator) -> np.ndarray:
    sc = load_scenario(task, "improved" if task == "route" else "paper")
    s0 = np.repeat(sc.s0[None], n, 0)
    s0[:, 3] += rng.uniform(-0.08, 0.08, n)
    if task == "balance":
        s0[:, 5] = rng.choice([-1, 1], n) * rng.uniform(0.3, 1.0, n)
        s0[:, 7] = [steady_turn_gamma_dot(P, b, a) for b, a in zip(s0[:, 3], s0[:, 5],
                                                                     strict=True)]
    else:
        s0[:, 0] += rng.uniform(-1, 1, n)
        s0[:, 1] += rng.uniform(-1, 1, n)
        s0[:, 2] = rng.uniform(-math.pi, math.pi, n)
    return s0


def controllers():
    # the task stand is the full robot's (its engines: tests/test_full_robot.py)
    return [pytest.param(c, id=f"{c.task}-{c.name}") for c in list_controllers()
            if c.extra.get("robot") != "full"]


def _engine_cases():
    # realism=paper with the zero law ("none") is left out: its plant, sensors, noise,
    # estimator and actuators are those every other law runs under realism=paper here,
    # and the numpy engine costs seconds per simulated second there (the suite's time)
    return [pytest.param(c.values[0], r, id=f"{c.id}-{r}") for c in controllers()
            for r in ("ideal", "paper") if not (r == "paper" and c.values[0].name == "none")]


@pytest.mark.parametrize("c, realism", _engine_cases())
def test_numba_engine_equals_numpy_engine_bit_for_bit(c, realism):
    """Every task x controller x realism, four runs with four seeds: the same bits; 3 s
    at 1 ms on the ideal robots, 1.5 s under realism=paper (1,500 samples of the
    sensors, noise and estimator per run, the numpy engine costing seconds per simulated
    second there; the 3 s runs of scripts/make_digests.py give the same digests from both
    engines, docs/numerics.md).

    Both engines run the same kernels, built from correctly rounded IEEE operations only
    (gyrover.elementary, no FMA, fixed order of every sum), so equality is exact on any
    CPU (docs/numerics.md)."""
    rng = np.random.default_rng(11)
    sc = load_scenario(c.task, c.name)
    s0 = starts(c.task, 4, rng)
    kw = dict(plant_params=P.as_array(), gains=c.gain_vector(sc.gains), ref=sc.ref,
              duration=3.0 if realism == "ideal" else 1.5, control_period=1e-3,
              distance=sc.task.distance, record_period=0.01)
    if realism == "paper":
        rb = build_robot(c.plant, Realism.preset("paper"))
        kw |= dict(robot=rb, hw_params=rb.hp)
    # each run its own seed (the noise differs run to run); one batch keeps the suite's
    # time down: the numpy engine under realism=paper costs seconds per simulated second
    kw["seeds"] = seed_for(1, np.arange(4))
    a = simulate_batch(c, s0, engine="numpy", **kw)
    b = simulate_batch(c, s0, engine="numba", **kw)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(b, f), getattr(a, f), err_msg=f)
    # trajectories too, whole: both drivers run the one rollout of gyrover.engine.loop
    # (a run's rows stop at its end, NaN after), not two loops that agree
    np.testing.assert_array_equal(b.trajectory, a.trajectory)
    np.testing.assert_array_equal(b.t, a.t)


def test_batch_equals_single_runs():
    c = get_controller("balance", "paper")
    rng = np.random.default_rng(3)
    s0 = starts("balance", 5, rng)
    b = simulate_batch(c, s0, engine="numba", plant_params=P.as_array(), duration=4.0)
    for i in range(5):
        r = simulate(c, s0[i], plant_params=P, duration=4.0)
        np.testing.assert_array_equal(b.final_state[i, :8], [r.final_state[k] for k in
                                                              r.final_state])


def test_fallen_runs_are_masked_and_reported():
    c = get_controller("balance", "paper")
    s0 = np.array([[0, 0, 0, math.pi / 2 + 0.1, 0, 0.5, 0, 0.0],   # far outside D: may fall
                   [0, 0, 0, math.pi / 2 + 0.1, 0, 0.5, 0,
                    steady_turn_gamma_dot(P, math.pi / 2 + 0.1, 0.5)]])
    g = c.gain_vector()
    g_weak = g.copy()
    # a huge guard makes u6 useless, so the first run falls while the second balances
    pp = P.as_array()
    for engine in ("numpy", "numba"):
        b = simulate_batch(c, s0, engine=engine, plant_params=pp, gains=np.stack([g_weak, g]),
                           duration=6.0, beta_min=1.4)
        assert b.fell[0] and not b.fell[1]
        assert 0 < b.t_fall[0] < 6 and math.isnan(b.t_fall[1])
        assert 1.4 < b.final_state[0, 3] < math.pi - 1.4


def test_engine_rejects_bad_arguments():
    c = get_controller("balance", "paper")
    with pytest.raises(ValueError):
        simulate_batch(c, np.zeros((2, 8)), plant_params=np.ones(4), duration=1.0)
    with pytest.raises(ValueError):
        simulate_batch(c, np.zeros((2, 8)), plant_params=P.as_array(), duration=1.0,
                       control_period=0.0)
    with pytest.raises(ValueError):
        simulate_batch(c, np.zeros((2, 8)), plant_params=P.as_array(), duration=1.0,
                       engine="gpu")


def _tracking_case(n: int = 12, seed: int = 5):
    sc = load_scenario("position", "improved")
    rng = np.random.default_rng(seed)
    s0 = np.repeat(sc.s0[None], n, 0)
    s0[:, 0] = rng.uniform(-1.5, 1.5, n)  # close enough that most reach the goal in 12 s
    s0[:, 1] = rng.uniform(-1.5, 1.5, n)
    s0[:, 2] = rng.uniform(-math.pi, math.pi, n)
    s0[-1, :2] = [40.0, 40.0]  # too far: never reaches the goal
    kw = dict(plant_params=P.as_array(), gains=sc.controller.gain_vector(sc.gains),
              ref=sc.ref, duration=12.0, control_period=1e-3, distance=sc.task.distance,
              goal_tolerance=0.05)
    return sc.controller, s0, kw


def test_stop_at_goal_ends_runs_at_their_goal_sample():
    # the compiled engine here; the numpy engine's stopped runs equal its bit for bit
    # (test_stop_at_goal_numba_equals_numpy)
    c, s0, kw = _tracking_case()
    full = simulate_batch(c, s0, engine="numba", record_period=1e-3, **kw)
    reached = np.isfinite(full.time_to_goal)
    assert reached.sum() >= 3 and not reached.all()
    st = simulate_batch(c, s0, engine="numba", stop_at_goal=True, **kw)
    np.testing.assert_array_equal(st.time_to_goal, full.time_to_goal)
    np.testing.assert_array_equal(st.fell, full.fell)
    for i in np.flatnonzero(reached):
        k = int(round(full.time_to_goal[i] / 1e-3))  # the sample at the goal
        assert full.t[k] == full.time_to_goal[i]
        np.testing.assert_array_equal(st.final_state[i, :8], full.trajectory[k, i, 1:9])
        np.testing.assert_array_equal(st.final_input[i], full.trajectory[k, i, 9:11])
    # the others run to the end exactly as without stopping
    np.testing.assert_array_equal(st.final_state[~reached], full.final_state[~reached])


def test_stop_at_goal_numba_equals_numpy():
    c, s0, kw = _tracking_case(8, seed=9)
    a = simulate_batch(c, s0, engine="numpy", stop_at_goal=True, **kw)
    b = simulate_batch(c, s0, engine="numba", stop_at_goal=True, **kw)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(b, f), getattr(a, f), err_msg=f)


def test_stop_at_goal_needs_a_goal():
    c = get_controller("balance", "paper")
    with pytest.raises(ValueError, match="goal distance"):
        simulate_batch(c, np.zeros((1, 8)) + [0, 0, 0, math.pi / 2, 0, 0.5, 0, 0.0],
                       plant_params=P.as_array(), duration=0.1, stop_at_goal=True)


def test_stop_at_goal_trajectory_ends_at_the_last_goal():
    c, s0, kw = _tracking_case(4, seed=5)
    s0 = s0[:3]  # all of these reach the goal
    for engine in ("numpy", "numba"):
        r = simulate_batch(c, s0, engine=engine, stop_at_goal=True, record_period=0.01, **kw)
        assert np.isfinite(r.time_to_goal).all()
        assert np.all(np.diff(r.t) > 0)  # no sample recorded twice
        last = np.max(r.time_to_goal)
        assert r.t[-1] == last < kw["duration"]


def test_full_robot_batch_through_rollout_numba():
    # the full robot is a Robot like the disk's: gyrover.batch runs a batch of its starts
    # (a region-of-attraction grid, a sweep) with its own signals and ends of a run, and
    # each run of the batch is the run made alone
    from gyrover.batch import compile_engine, rollout_numba
    from gyrover.engine.spec import COLUMNS, REASONS, make_batch_spec
    from gyrover.full.control import lqr_gain
    from gyrover.full.params import FullParams
    from gyrover.full.robot import END_REASONS, OUTPUT_NAMES, build_full_robot, initial_state
    from gyrover.full.run import simulate_full

    fp = FullParams()
    rb = build_full_robot(fp, "lqr", K=lqr_gain(fp))
    c = get_controller("stand", "lqr")
    s8 = np.zeros((4, 8))
    s8[:, 3] = math.pi / 2 + np.array([0.05, 0.3, -0.6, 0.0])
    s8[:, 6] = [0.0, 1.0, -2.0, 25.0]  # the last one throws the wheel off the ground
    s0 = initial_state(fp, s8)
    spec = make_batch_spec(c, s0, plant_params=fp.disk_params().as_array(), robot=rb,
                           duration=1.0, max_step=2.5e-4, record_period=0.01)
    assert compile_engine(spec).kind == "per-run"
    b = rollout_numba(spec)
    assert b.columns == COLUMNS + OUTPUT_NAMES
    assert set(b.reason) <= set(REASONS + END_REASONS)
    assert b.reason[0] == "duration" and b.reason[3] == "lift-off"
    assert b.output_min.shape == (4, len(OUTPUT_NAMES))
    for i in range(4):
        one = simulate_full(c, rb, s0[i], ctrl_params=fp.disk_params().as_array(),
                            duration=1.0)
        np.testing.assert_array_equal(one.final_state[0], b.final_state[i])
        assert one.t_end[0] == b.t_end[i]
        rows = b.trajectory[:b.n_rows[i], i]
        np.testing.assert_array_equal(one.column("normal_force"),
                                      rows[:, b.columns.index("normal_force")])
        np.testing.assert_array_equal(one.column("beta"), rows[:, b.columns.index("beta")])


@pytest.mark.parametrize("engine", ["numpy", "numba"])
@pytest.mark.parametrize("record", [None, 0.1])
def test_a_batch_of_no_runs_gives_empty_results(engine, record):
    # (the trajectory's row count was the maximum of an empty array: a ValueError)
    r = simulate_batch(get_controller("balance", "paper"), np.zeros((0, 8)), engine=engine,
                       plant_params=P.as_array(), duration=0.1, record_period=record)
    assert r.final_state.shape == (0, 8) and r.t_end.shape == (0,)
    if record is None:
        assert r.trajectory is None
    else:
        assert r.trajectory.shape[:2] == (0, 0) and r.t.shape == (0,)
