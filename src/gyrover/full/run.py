"""``gyrover run TASK --robot full``: run a scenario on the full robot and summarise it.

Scenarios are resolved by the one loader, :func:`gyrover.scenario.load_scenario` with
``robot = "full"`` (its keys: the disk's initial state plus ``theta0``, ``theta_dot0``,
``beta_a_dot0``; the simulation settings, ``max_step`` defaulting to 2.5e-4 s; every
field of :class:`gyrover.full.params.FullParams` in place of the disk's ``m R Ix Iz g``;
the controller's gains; the task's keys; ``h_comp`` and ``inner_loop``, see
docs/scenarios.md). :func:`load_full_scenario` is that call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..model import SB, SG
from ..scenario import (
    FULL_EXTRA_KEYS,
    FULL_MAX_STEP,
    FULL_STATE_KEYS,
    INNER_LOOPS,
    Scenario,
    load_scenario,
)
from .robot import build_full_robot
from .sim import COLUMNS, FullResult, simulate_full

__all__ = ["load_full_scenario", "run_full", "FULL_STATE_KEYS", "EXTRA_KEYS", "FULL_MAX_STEP",
           "INNER_LOOPS", "simulate_scenario", "summarise_full", "write_full_outputs"]

EXTRA_KEYS = FULL_EXTRA_KEYS


def load_full_scenario(task: str, controller: str = "paper", *, file: str | Path | None = None,
                       overrides: dict | None = None) -> Scenario:
    """``load_scenario(..., robot="full")``; raises :class:`~gyrover.scenario.ScenarioError`
    on bad input."""
    return load_scenario(task, controller, file=file, overrides=overrides, robot="full")


def simulate_scenario(sc: Scenario) -> FullResult:
    """Run a resolved full-robot scenario."""
    f = _setup(sc)
    rb = build_full_robot(f.params, f.onboard, kind=sc.controller.plant, h_comp=f.h_comp,
                          K=f.K, gamma_ref=float(sc.s0[SG]), period=sc.sim.control_period,
                          schedule=f.schedule)
    s = sc.sim
    return simulate_full(
        sc.controller, rb, sc.s0, ctrl_params=sc.params.as_array(),
        gains=sc.controller.gain_vector(sc.gains), ref=sc.ref, duration=s.duration,
        control_period=s.control_period, max_step=s.max_step, beta_min=s.beta_min,
        record_period=s.record_period, distance=sc.task.distance,
        goal_tolerance=float(sc.values.get("goal_tolerance") or 0.05),
    )


def _f(x) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def _setup(sc: Scenario):
    if sc.full is None:
        raise ValueError("not a full-robot scenario (load it with robot='full')")
    return sc.full


def summarise_full(sc: Scenario, r: FullResult) -> dict:
    """Summary of run 0 (every figure from its trajectory or its final state)."""
    fs = r.final_state[0]
    names = COLUMNS[1:15]
    t = r.column("t")
    beta = r.column("beta")
    x, y = r.column("x"), r.column("y")
    out: dict = {
        "task": sc.task.name, "controller": sc.controller.name, "robot": "full",
        "onboard": sc.full.onboard, "h_comp": sc.full.h_comp,
        "fell": bool(r.status[0] != 0), "end_reason": r.reason[0],
        "t_end": float(r.t_end[0]), "duration": sc.sim.duration,
        "control_period": sc.sim.control_period, "max_step": sc.sim.max_step,
        "final_state": {n: _f(fs[i]) for i, n in enumerate(names)},
        "final_lean_error": _f(fs[SB] - math.pi / 2),
        "max_abs_lean_error": _f(r.max_abs_lean_error[0]),
        "min_normal_force": _f(r.min_normal_force[0]),
        "max_friction_use": _f(r.max_friction_use[0]), "mu": sc.full.params.mu,
        "flywheel_momentum": sc.full.params.h,
        "max_abs_tilt": _f(np.max(np.abs(r.column("beta_a")))),
        "max_abs_tilt_rate": _f(np.max(np.abs(r.column("beta_a_dot")))),
        "max_abs_tau_t": _f(np.max(np.abs(r.column("tau_t")))),
        "max_abs_tau_d": _f(np.max(np.abs(r.column("tau_d")))),
    }
    last = t >= t[-1] - 10.0
    out["lean_error_last_10s"] = _f(np.max(np.abs(beta[last] - math.pi / 2)))
    out["max_contact_drift"] = _f(np.max(np.hypot(x - x[0], y - y[0])))
    if sc.task.name == "stand":
        out["settled"] = bool(r.status[0] == 0 and out["lean_error_last_10s"] < 0.01
                              and out["max_contact_drift"] < 0.5)
    if sc.task.distance is not None:
        s8 = fs[:8]
        out["final_distance_to_goal"] = _f(sc.task.distance(s8, sc.ref))
        out["goal_tolerance"] = sc.values.get("goal_tolerance")
        out["time_to_goal"] = _f(r.time_to_goal[0])
    if sc.task.summary is not None:
        out.update(sc.task.summary(fs[:8], sc.ref))
    return out


@dataclass
class FullRunOutput:
    scenario: Scenario
    result: FullResult
    summary: dict


def run_full(sc: Scenario) -> FullRunOutput:
    """Simulate and summarise."""
    r = simulate_scenario(sc)
    return FullRunOutput(sc, r, summarise_full(sc, r))


def write_full_outputs(out: FullRunOutput, directory: str | Path) -> None:
    """``trajectory.csv`` (columns :data:`gyrover.full.sim.COLUMNS`) and ``summary.json``."""
    import json

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    out.result.to_csv(d / "trajectory.csv")
    (d / "summary.json").write_text(json.dumps(out.summary, indent=2, allow_nan=False) + "\n")


