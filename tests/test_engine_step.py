"""External actions through gyrover.engine.step.BatchStep reproduce the engine's own
rollout bit for bit: the plant step is the loop's (same kernels, same order), so a law
evaluated outside on the observations gives the same trajectory as the compiled law."""

from __future__ import annotations

import math

import numpy as np
import pytest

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
