"""External actions through gyrover.engine.step.BatchStep reproduce the engine's own
rollout bit for bit: the plant step is the loop's (same kernels, same order), so a law
evaluated outside on the observations gives the same trajectory as the compiled law."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fresh_process import run_fresh

from gyrover import Params
from gyrover.control import get_controller
from gyrover.control.balance import steady_turn_gamma_dot
from gyrover.engine import simulate_batch
from gyrover.engine.step import BatchStep
from gyrover.hardware import build_robot
from gyrover.hardware.settings import Realism

P = Params()


def _starts(n: int, seed: int = 4) -> np.ndarray:
    rng = np.random.default_rng(seed)
    s0 = np.zeros((n, 8))
    s0[:, 3] = math.pi / 2 + rng.uniform(-0.9, 0.9, n)  # some fall
    s0[:, 5] = rng.choice([-1.0, 1.0], n) * rng.uniform(0.2, 1.2, n)
    s0[:, 7] = steady_turn_gamma_dot(P, s0[:, 3], s0[:, 5])
    return s0


def _drive(env: BatchStep, c, s0: np.ndarray, steps: int):
    """Prop. 1 evaluated outside the engine, on the observations (numpy, batch)."""
    obs = env.reset(s0)
    n = s0.shape[0]
    pc = np.repeat(P.as_array()[:, None], n, 1)
    g = np.repeat(c.gain_vector()[:, None], n, 1)
    ref = np.zeros((1, n))
    cs = np.zeros((c.n_memory, n))
    u = np.zeros((2, n))
    sh = np.ascontiguousarray(obs.T)
    c.init(sh, pc, g, ref, cs)
    for k in range(steps):
        sh = np.ascontiguousarray(obs.T)
        c.law(k * env.control_period, sh, pc, g, ref, cs, u)
        state, obs, status = env.step(u.T)
    return state, status


@pytest.mark.parametrize("engine", ["numba", "numpy"])
def test_external_prop1_equals_the_engine_bit_for_bit(engine):
    c = get_controller("balance", "paper")
    s0 = _starts(9)
    steps = 400
    env = BatchStep("torque", plant_params=P.as_array(), n=len(s0), engine=engine,
                    beta_min=0.8)
    state, status = _drive(env, c, s0, steps)
    ref = simulate_batch(c, s0, engine=engine, plant_params=P.as_array(),
                         duration=steps * 1e-3, beta_min=0.8)
    assert 0 < (status == 1).sum() < len(s0)  # falls and survivors both exercised
    np.testing.assert_array_equal(state, ref.final_state)
    np.testing.assert_array_equal(np.array(["duration", "fell", "non_finite"])[status],
                                  ref.reason)


def test_external_actions_on_the_sec7_hardware_equal_the_engine():
    """Sensors, estimator, motor lag and friction: the observations the law sees and the
    state it drives are those of the compiled rollout (both compile the robot's kernels).
    Prop. 1 computes with + - * / sqrt and the package's own sin/cos only, so its numpy
    evaluation outside gives the same bits as its compiled one on any CPU; a law calling
    numpy's exp or tanh would not, until issue 9's own elementary functions land."""
    c = get_controller("balance", "paper")
    robot = build_robot("torque", Realism.preset("paper"))
    s0 = _starts(4, seed=6)
    s0[:, 3] = math.pi / 2 + 0.05
    s0[:, 7] = steady_turn_gamma_dot(P, s0[:, 3], s0[:, 5])
    steps = 300
    env = BatchStep(robot, plant_params=P.as_array(), n=len(s0))
    state, status = _drive(env, c, s0, steps)
    ref = simulate_batch(c, s0, engine="numba", plant_params=P.as_array(), robot=robot,
                         duration=steps * 1e-3)
    np.testing.assert_array_equal(state, ref.final_state)


def test_ended_runs_freeze_and_reset_restarts_them():
    env = BatchStep("torque", plant_params=P.as_array(), n=2)
    s0 = np.array([[0, 0, 0, 0.35, 0, 0, 0, 0.0], [0, 0, 0, math.pi / 2, 0, 0, 0, 0.0]])
    env.reset(s0)
    for _ in range(200):
        state, _, status = env.step(np.zeros((2, 2)))
    assert list(status) == [1, 0]  # the first fell over (no control), the upright one stays
    frozen = state[0].copy()
    state, _, status = env.step(np.zeros((2, 2)))
    np.testing.assert_array_equal(state[0], frozen)
    obs = env.reset(s0, mask=np.array([True, False]))
    assert list(env.status) == [0, 0]
    np.testing.assert_array_equal(obs[0], s0[0])


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="engine"):
        BatchStep("torque", plant_params=P.as_array(), n=1, engine="gpu")
    with pytest.raises(ValueError, match="control_period"):
        BatchStep("torque", plant_params=P.as_array(), n=1, control_period=0.0)
    with pytest.raises(ValueError, match="plant_params"):
        BatchStep("torque", plant_params=[1.0, np.nan, 1.0, 1.0, 9.81], n=1)
    env = BatchStep("torque", plant_params=P.as_array(), n=2)
    with pytest.raises(ValueError, match="shape"):
        env.reset(np.zeros((3, 8)))
    with pytest.raises(ValueError, match="finite"):
        env.reset(np.full((2, 8), np.nan))


@pytest.mark.parametrize("engine", ["numba", "numpy"])
def test_a_run_reset_mid_way_is_the_run_started_fresh(engine):
    """Per-run clocks: a run reset at sample 40 (the others running on) restarts at
    k = 0 with its new seed; on the Sec. 7 hardware (sensor schedules and noise depend on
    k and the seed) it then equals a fresh BatchStep's run, bit for bit."""
    robot = build_robot("torque", Realism.preset("paper"))
    s0 = _starts(3, seed=8)
    s0[:, 3] = math.pi / 2 + 0.02
    s0[:, 7] = steady_turn_gamma_dot(P, s0[:, 3], s0[:, 5])
    rng = np.random.default_rng(1)
    acts = rng.uniform(-0.05, 0.05, size=(60, 3, 2))
    env = BatchStep(robot, plant_params=P.as_array(), n=3, engine=engine)
    env.reset(s0)
    for a in acts[:40]:
        env.step(a)
    mask = np.array([False, True, False])
    seeds = np.array([0, 12345, 0], dtype=np.uint64)
    obs = env.reset(s0, mask, seeds=seeds)
    assert list(env.k) == [40, 0, 40]
    fresh = BatchStep(robot, plant_params=P.as_array(), n=1, engine=engine,
                      seeds=seeds[1:2])
    fobs = fresh.reset(s0[1:2])
    np.testing.assert_array_equal(obs[1], fobs[0])
    for a in acts[40:]:
        state, obs, _ = env.step(a)
        fstate, fobs, _ = fresh.step(a[1:2])
        np.testing.assert_array_equal(state[1], fstate[0])
        np.testing.assert_array_equal(obs[1], fobs[0])
    assert list(env.k) == [60, 20, 60]


def test_threads_do_not_change_the_bits():
    n = 96
    s0 = _starts(n, seed=2)
    rng = np.random.default_rng(3)
    out = []
    for threads in (1, 3):
        env = BatchStep("torque", plant_params=P.as_array(), n=n, threads=threads,
                        beta_min=0.8)
        assert env.threads == threads
        env.reset(s0)
        for _ in range(30):
            state, obs, status = env.step(rng.uniform(-0.5, 0.5, size=(n, 2)))
        out.append((state, obs, status, env.end_state.copy()))
        env.close()
        rng = np.random.default_rng(3)
    assert 0 < (out[0][2] == 1).sum() < n
    for a, b in zip(*out, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("engine", ["numba", "numpy"])
def test_step_mask_and_the_state_that_ended_a_run(engine):
    env = BatchStep("torque", plant_params=P.as_array(), n=3, engine=engine)
    s0 = np.zeros((3, 8))
    s0[:, 3] = [0.35, math.pi / 2, math.pi / 2 - 0.2]
    env.reset(s0)
    mask = np.array([True, True, False])
    for _ in range(100):
        state, obs, status = env.step(np.zeros((3, 2)), mask)
    np.testing.assert_array_equal(state[2], s0[2])  # never stepped
    assert list(env.k) == [env.k[0], 100, 0] and list(status) == [1, 0, 0]
    # the fallen run keeps its last state inside the bounds; end_state is past them,
    # and the (exact) observation shows it
    assert env.state[0, 3] > env.beta_min >= env.end_state[0, 3]
    np.testing.assert_array_equal(obs[0], env.end_state[0])
    with pytest.raises(ValueError, match="mask"):
        env.step(np.zeros((3, 2)), np.ones(2, dtype=bool))
    with pytest.raises(ValueError, match="actions"):
        env.step(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="seeds"):
        env.reset(s0, seeds=np.zeros(2))


@pytest.mark.parametrize("n", [70, 5])
def test_lane_step_equals_the_per_run_step_bit_for_bit(n):
    """The SIMD lane step (blocks of LANES runs, padded; one-run blocks below LANES) gives
    the per-run plant step's bits: falls, a step mask, resets mid-way, sub-steps."""
    s0 = _starts(n, seed=5)
    rng = np.random.default_rng(9)
    acts = rng.uniform(-0.4, 0.4, size=(40, n, 2))
    masks = rng.random((40, n)) > 0.1
    out = []
    for lanes in (True, False):
        env = BatchStep("torque", plant_params=P.as_array(), n=n, lanes=lanes,
                        beta_min=0.8, control_period=0.01, max_step=2.5e-3)
        assert env.lanes is lanes
        env.reset(s0)
        rows = []
        for j, (a, m) in enumerate(zip(acts, masks, strict=True)):
            if j == 20:
                env.reset(s0[::-1].copy(), mask=env.status != 0)
            rows.append(env.step(a, m) + (env.end_state.copy(), env.k.copy()))
        out.append(rows)
        env.close()
    assert 0 < (out[0][19][2] == 1).sum() < n  # falls before the reset
    for ra, rb in zip(*out, strict=True):
        for a, b in zip(ra, rb, strict=True):
            np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="lane"):
        BatchStep("velocity", plant_params=P.as_array(), n=2, lanes=True)


def test_only_a_robot_declaring_the_lane_block_runs_in_it():
    """The hand-written lane forms (BatchStep's lane step, the Prop. 1 block) integrate the
    ideal torque plant; a robot of the same kind and state length that does not declare
    ``lane_block`` (other dynamics, as the hardware robots' could be) is stepped by its
    own kernels."""
    import dataclasses

    from gyrover.engine import make_batch_spec
    from gyrover.engine.lanes import prop1_lanes_cover
    from gyrover.robot import ideal_robot

    ideal = ideal_robot("torque")
    other = dataclasses.replace(ideal, lane_block="")
    assert other.lanes and other.kind == "torque" and other.n_state == 8
    assert BatchStep(ideal, plant_params=P.as_array(), n=40).lanes
    assert not BatchStep(other, plant_params=P.as_array(), n=40).lanes
    with pytest.raises(ValueError, match="lane_block"):
        BatchStep(other, plant_params=P.as_array(), n=40, lanes=True)
    c = get_controller("balance", "paper")
    s0 = _starts(40, seed=1)
    for rb, expect in ((ideal, True), (other, False)):
        spec = make_batch_spec(c, s0, plant_params=P.as_array(), robot=rb, duration=0.01)
        assert prop1_lanes_cover(spec) is expect


_LANE_STEP_ASM = """
import re, numpy as np
from gyrover import Params
from gyrover.engine.lanes import lane_step_engine
from gyrover.engine.step import BatchStep
n = 64
s0 = np.zeros((n, 8)); s0[:, 3] = np.pi / 2; s0[:, 7] = 10.0
for lanes in (True, False):
    env = BatchStep("torque", plant_params=Params().as_array(), n=n, control_period=0.01,
                    max_step=1e-3, threads=1, lanes=lanes)
    env.reset(s0); env.step(np.zeros((n, 2)))
    fn = lane_step_engine().fn if lanes else env._fn[0]
    asm = "\\n".join(fn.inspect_asm().values())
    print(len(re.findall(r"\\tv?\\w+pd\\t", asm)))
"""


def test_the_lane_step_is_simd_code(tmp_path):
    """The lane step compiled afresh (numba cannot inspect cached code) is vector code:
    packed-double instructions, of whatever width the CPU has, several times the per-run
    step's. Compiled with Python's error model, each division's zero test kept LLVM from
    vectorising the lane loops: 143 against the per-run step's count of about as many
    (Xeon: 119 ns per RK4 sub-step per run instead of 45)."""
    lanes, per_run = map(int, run_fresh(_LANE_STEP_ASM, tmp_path, timeout=600).split()[-2:])
    assert lanes > 3 * per_run, (lanes, per_run)


def _stand_robot(**keys):
    """The full robot of ``gyrover run stand --controller lqr --robot full``: the on-board
    LQR balances it (the outer law's command is zero)."""
    from gyrover.full.robot import build_full_robot
    from gyrover.full.run import load_full_scenario

    sc = load_full_scenario("stand", "lqr", overrides=keys)
    f = sc.full
    rb = build_full_robot(f.params, f.onboard, kind=sc.controller.plant, K=f.K,
                          period=sc.sim.control_period, realism=f.realism, sensors=f.sensors)
    return sc, rb


def _stand_starts(sc, rows):
    from gyrover.full.robot import S_BA

    s0 = np.repeat(sc.s0[None], len(rows), 0)
    for i, (lean, tilt) in enumerate(rows):
        s0[i, 3] = math.pi / 2 + lean
        s0[i, S_BA] = tilt
    return s0


@pytest.mark.parametrize("engine,duration,rows,expect", [
    # numba: a tilt range end mid-way (0.329 s), a tilt rate end at 5 ms, two that stand
    ("numba", 0.35, [(-0.6, -1.0), (0.2, 0.0), (0.5, 0.0), (-0.1, 0.5)],
     ["tilt range", "running", "tilt rate", "running"]),
    # numpy (slow on the full robot: a short run): the tilt rate end and two that stand
    ("numpy", 0.03, [(0.5, 0.0), (0.2, 0.0), (-0.1, 0.5)],
     ["tilt rate", "running", "running"]),
])
def test_the_full_robot_in_batchstep_equals_its_rollout_bit_for_bit(engine, duration, rows,
                                                                     expect):
    """The full robot's own end checks (lift-off, slip, tilt range, tilt rate) run in the
    step as in the rollout: same kernel, after the hold, on the held state. Stepped with
    the outer law's (zero) command, BatchStep gives the states, end reasons and end times
    of gyrover.full's rollout (simulate_full: the engine's simulate_batch), bit for bit."""
    from gyrover.full.run import simulate_full

    sc, rb = _stand_robot()
    s0 = _stand_starts(sc, rows)
    n = len(rows)
    ref = simulate_full(sc.controller, rb, s0, ctrl_params=sc.params.as_array(),
                        duration=duration, max_step=2.5e-4, record_period=None,
                        engine=engine)
    assert ref.reason == expect
    env = BatchStep(rb, plant_params=sc.params.as_array(), n=n, max_step=2.5e-4,
                    engine=engine, seeds=np.zeros(n, dtype=np.uint64))
    assert env.reasons[4:] == ("lift-off", "slip", "tilt range", "tilt rate")
    env.reset(s0)
    for _ in range(round(duration / 1e-3)):
        state, _, status = env.step(np.zeros((n, 2)))
    np.testing.assert_array_equal(state, ref.final_state)
    assert [r or "running" for r in env.end_reason] == ref.reason
    np.testing.assert_array_equal(env.t, ref.t_end)  # a robot's end: at its sample
    ended = status != 0
    np.testing.assert_array_equal(env.end_state[ended], state[ended])
    # an ended run stays ended, its state frozen
    state2, _, status2 = env.step(np.ones((n, 2)))
    np.testing.assert_array_equal(state2[ended], state[ended])
    np.testing.assert_array_equal(status2, status)


@pytest.mark.parametrize("engine,duration", [("numba", 0.3), ("numpy", 0.02)])
def test_the_full_robot_with_sensors_in_batchstep_equals_its_rollout(engine, duration):
    """realism = paper: the full robot's observe writes its estimates into the state (the
    on-board LQR reads them at the hold); the step keeps them there on both engines, with
    each run's noise seed, and gives the rollout's bits."""
    from gyrover.full.robot import S_EST0
    from gyrover.full.run import simulate_full

    sc, rb = _stand_robot(realism="paper")
    rows = [(0.2, 0.0), (0.5, 0.0), (-0.1, 0.5)]
    s0 = _stand_starts(sc, rows)
    n = len(rows)
    seeds = np.array([7, 8, 9], dtype=np.uint64)
    ref = simulate_full(sc.controller, rb, s0, ctrl_params=sc.params.as_array(),
                        duration=duration, max_step=2.5e-4, record_period=None,
                        engine=engine, seeds=seeds)
    assert ref.reason == ["running", "tilt rate", "running"]
    env = BatchStep(rb, plant_params=sc.params.as_array(), n=n, max_step=2.5e-4,
                    engine=engine, seeds=seeds)
    env.reset(s0)
    steps = round(duration / 1e-3)
    for _ in range(steps):
        state, _, _ = env.step(np.zeros((n, 2)))
    assert [r or "running" for r in env.end_reason] == ref.reason
    # the mechanism, motors and loop states: the rollout's bits
    np.testing.assert_array_equal(state[:, :S_EST0], ref.final_state[:, :S_EST0])
    # the estimate registers: a running run has been observed at its new sample (the
    # observation the next action is computed from), which a rollout ending there never
    # makes: they are those of the rollout one sample longer; the run its robot ended
    # keeps those of its last sample, as the rollout does
    longer = simulate_full(sc.controller, rb, s0, ctrl_params=sc.params.as_array(),
                           duration=(steps + 1) * 1e-3, max_step=2.5e-4, record_period=None,
                           engine=engine, seeds=seeds)
    run = env.status == 0
    np.testing.assert_array_equal(state[run, S_EST0:], longer.final_state[run, S_EST0:])
    np.testing.assert_array_equal(state[~run], ref.final_state[~run])
    assert not np.array_equal(state[run, S_EST0:], ref.final_state[run, S_EST0:])


@pytest.mark.parametrize("engine", ["numba", "numpy"])
def test_a_fall_on_the_velocity_robot_keeps_the_held_state_as_the_rollout(engine):
    """The rate servo's hold (eq. 18: the rates are the commands) is part of the run's
    state at its last sample: a run that falls keeps that held state, as the rollout does
    (BatchStep kept the state before the hold until the full robot's checks came in: off
    by 0.053 rad/s in the rates of these falls, measured once by hand on the step.py of
    commit ac1d0d2)."""
    c = get_controller("position", "paper")
    n = 6
    rng = np.random.default_rng(1)
    s0 = np.zeros((n, 8))
    s0[:, 0], s0[:, 1] = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
    s0[:, 3] = math.pi / 2 + rng.uniform(-0.35, 0.35, n)
    s0[:, 6] = rng.uniform(-4, 4, n)
    goal = np.array([0.0, 0.0])
    env = BatchStep("velocity", plant_params=P.as_array(), n=n, engine=engine, beta_min=1.2)
    obs = env.reset(s0)
    pc = np.repeat(P.as_array()[:, None], n, 1)
    g = np.repeat(c.gain_vector()[:, None], n, 1)
    ref = np.repeat(goal[:, None], n, 1)
    cs, u = np.zeros((c.n_memory, n)), np.zeros((2, n))
    c.init(np.ascontiguousarray(obs.T), pc, g, ref, cs)
    for k in range(500):
        c.law(k * 1e-3, np.ascontiguousarray(obs.T), pc, g, ref, cs, u)
        state, obs, status = env.step(u.T)
    r = simulate_batch(c, s0, engine=engine, plant_params=P.as_array(), ref=goal,
                       duration=0.5, beta_min=1.2)
    assert 0 < (status == 1).sum() < n
    np.testing.assert_array_equal(state, r.final_state)
    np.testing.assert_array_equal(env.t, r.t_end)
