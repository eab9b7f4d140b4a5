"""Run one scenario and summarise it (what ``gyrover run`` does)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._json import dumps
from .model import STATE_NAMES, lean_acceleration
from .scenario import Scenario, engine_kwargs
from .sim import Result, simulate

__all__ = ["ENGINES", "RunOutput", "run_scenario", "summarise", "write_outputs"]


@dataclass
class RunOutput:
    scenario: Scenario
    result: Result
    summary: dict


def _finite_or_none(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def summarise(sc: Scenario, res: Result, engine: str = "numba") -> dict:
    """The run summary; every figure is computed from the trajectory's last row or the run."""
    final = res.final_state
    sfinal = np.array([final[n] for n in STATE_NAMES])
    e_final = final["beta"] - math.pi / 2
    summary: dict = {
        "task": sc.task.name,
        "controller": sc.controller.name,
        "plant": sc.controller.plant,
        "fell": bool(res.fell),
        "t_fall": _finite_or_none(res.t_fall),
        "end_reason": res.reason,  # duration, fell, non_finite or goal
        "duration": float(res.t[-1]),
        "control_period": sc.sim.control_period,
        "seed": sc.sim.seed,
        "engine": engine if sc.sim.control_period > 0 else "solve_ivp",
        "realism": sc.values.get("realism", "ideal"),
        "final_state": final,
        "final_lean_error": e_final,
        "max_abs_lean_error": res.meta["max_abs_lean_error"],
    }
    if sc.task.name == "balance":
        from .control.balance import in_domain_D

        v = sc.values
        sg, inside = in_domain_D(sc.params, v["beta0"], v["alpha_dot0"], v["beta_dot0"],
                                 v["gamma_dot0"])
        summary.update(
            gamma_dot0=v["gamma_dot0"],
            gamma_dot0_source=sc.notes.get("gamma_dot0", "given"),
            beta_ddot0=float(lean_acceleration(sc.params, v["beta0"], v["alpha_dot0"],
                                               v["gamma_dot0"])),
            sigma=sg,
            in_domain_D=inside,
        )
    if sc.task.distance is not None:
        d = float(sc.task.distance(sfinal, sc.ref))
        summary["final_distance_to_goal"] = d
        summary["goal_tolerance"] = sc.values.get("goal_tolerance")
        summary["time_to_goal"] = res.meta.get("time_to_goal")
    if sc.task.summary is not None:
        summary.update(sc.task.summary(sfinal, sc.ref))
    ttg = summary.get("time_to_goal")
    summary["success"] = bool(sc.task.judge(res.fell, res.reason, sfinal,
                                            np.nan if ttg is None else ttg, sc.values))
    summary["criterion"] = sc.task.criterion(sc.values)
    return summary


ENGINES: tuple[str, ...] = ("numba", "numpy")


def run_scenario(sc: Scenario, engine: str = "numba") -> RunOutput:
    """Simulate a resolved scenario and summarise it.

    ``engine`` is ``"numba"`` (compiled) or ``"numpy"`` (the reference loop); both give
    the same bits for sampled control. Continuous control (``control_period = 0``)
    always runs in ``solve_ivp``.
    """
    if engine not in ENGINES:
        raise ValueError(f"unknown engine {engine!r}; expected one of {', '.join(ENGINES)}")
    kw = engine_kwargs(sc)
    kw.update(plant_params=sc.params, gains=sc.gains)  # simulate() takes the models
    res = simulate(sc.controller, sc.s0, record_period=sc.sim.record_period, seed=sc.sim.seed,
                   engine=engine, **kw)
    return RunOutput(sc, res, summarise(sc, res, engine))


def write_outputs(out: RunOutput, directory: str | Path) -> None:
    """Write ``trajectory.csv`` and ``summary.json`` into ``directory``."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    out.result.to_csv(d / "trajectory.csv")
    (d / "summary.json").write_text(dumps(out.summary) + "\n")
