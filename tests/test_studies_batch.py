"""gyrover.studies.batch: every study judges a run by its task's criterion, as `gyrover run`."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from gyrover.run import run_scenario
from gyrover.scenario import load_scenario
from gyrover.sim import simulate_batch
from gyrover.studies.batch import batch_kwargs, criterion, steps_taken, success
from gyrover.tasks import GOAL_TOLERANCE, LEAN_TOLERANCE

HALF_PI = 0.5 * math.pi


def _batch(lean_errors, fell, reason, time_to_goal=None):
    n = len(lean_errors)
    fs = np.zeros((n, 8))
    fs[:, 3] = HALF_PI + np.asarray(lean_errors, float)
    ttg = np.full(n, np.nan) if time_to_goal is None else np.asarray(time_to_goal, float)
    return SimpleNamespace(final_state=fs, fell=np.asarray(fell), reason=np.asarray(reason),
                           time_to_goal=ttg)


def test_balance_success_is_the_task_criterion_and_non_finite_fails():
    sc = load_scenario("balance", "paper")
    r = _batch([0.0, 0.5 * LEAN_TOLERANCE, 1.5 * LEAN_TOLERANCE, 0.0, 0.0],
               [False, False, False, True, False],
               ["duration", "duration", "duration", "fell", "non_finite"])
    # a run that went non-finite fails although its last state (here upright) looks fine
    np.testing.assert_array_equal(success(sc, r), [True, True, False, False, False])
    # a key overrides the scenario's tolerance (roa --tol)
    np.testing.assert_array_equal(success(sc, r, lean_tolerance=2 * LEAN_TOLERANCE),
                                  [True, True, True, False, False])


def test_tracking_success_needs_the_goal_and_no_fall():
    sc = load_scenario("position", "improved")
    r = _batch([0.0] * 4, [False, False, True, False],
               ["duration", "goal", "fell", "non_finite"], [np.nan, 3.0, 2.0, 1.0])
    np.testing.assert_array_equal(success(sc, r), [False, True, False, False])


def test_criterion_in_words_names_the_tolerance_and_the_run_length():
    b = criterion(load_scenario("balance", "paper"), 6.0)
    assert f"< {LEAN_TOLERANCE:g} rad" in b and "T = 6 s" in b
    t = criterion(load_scenario("line", "improved"), 20.0, stop_at_goal=True)
    assert f"{GOAL_TOLERANCE:g} m" in t and t.endswith("runs end at the goal")


@pytest.mark.parametrize("task, controller, over", [
    ("balance", "paper", {"beta0": HALF_PI + 0.1, "alpha_dot0": 0.5}),
    ("balance", "paper", {"beta0": HALF_PI + 0.6, "alpha_dot0": 0.2, "gamma_dot0": 0.0}),
    ("position", "improved", {"x0": 1.0, "y0": 0.5}),
])
def test_run_and_a_batch_give_the_same_verdict(task, controller, over):
    # `gyrover run` (run_scenario) and a study (success over a batch) judge the same run
    # through TaskSpec.judge: one verdict, whether it is true or false
    sc = load_scenario(task, controller, overrides={**over, "duration": 4.0})
    one = run_scenario(sc).summary["success"]
    b = simulate_batch(sc.controller, sc.s0[None], engine="numba", **batch_kwargs(sc))
    assert bool(success(sc, b)[0]) == one


def test_steps_taken_counts_each_run_to_its_end():
    r = SimpleNamespace(t_end=np.array([1.0, 0.25, 2.0]))
    assert steps_taken(r, 2.0, 1e-3) == 3250
    old = SimpleNamespace(fell=np.array([False, True]), t_fall=np.array([np.nan, 0.5]),
                          time_to_goal=np.array([1.0, np.nan]))
    assert steps_taken(old, 2.0, 0.01) == 250
    assert steps_taken(old, 2.0, 0.01, stop_at_goal=True) == 150


def test_studies_refuse_continuous_control():
    with pytest.raises(ValueError, match="sampled control"):
        batch_kwargs(load_scenario("balance", "paper", overrides={"control_period": 0.0}))
