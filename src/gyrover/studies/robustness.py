"""Monte Carlo robustness (``gyrover robustness``): seeded variations of one scenario.

Each run ``i`` of a study with base seed ``S`` gets its own uint64 seed
``seed_for(S, i)`` (sensor noise), its own plant parameters (m, R, Ix each scaled by a
factor uniform in [1 - mismatch, 1 + mismatch]; the controller keeps the nominal model)
and a perturbed start. Everything is drawn by the one start sampler
(:func:`gyrover.studies.sampling.uniforms`, counter-based), so a run does not depend on how many
runs are made or how they are chunked.

Success is the task's criterion (:mod:`gyrover.tasks`), as in every study: balance, not
fallen and ``|beta(T) - pi/2| < lean_tolerance`` at the end; tracking, not fallen and
within ``goal_tolerance`` of the goal during the run. For balance the summary also
reports how far the steering and wheel rates came down (``final_*_ratio``, and the count
of successful runs whose rates fell below ``rate_fraction`` of their start).
"""

from __future__ import annotations

import math

import numpy as np

from .._rng import seed_for
from ..control.balance import steady_turn_gamma_dot
from ..distributed import run_batch
from ..model import SA, SAD, SB, SGD, SX, SY
from ..scenario import Scenario, load_scenario
from .batch import batch_kwargs, criterion, success
from .sampling import uniforms

__all__ = ["variations", "robustness", "SPREAD"]

#: Half-widths of the start perturbations (times ``start_spread``): lean [rad], balance
#: steering and wheel rates (relative), tracking start position [m] and heading [rad].
SPREAD: dict[str, float] = {"beta0": 0.05, "alpha_dot0": 0.2, "gamma_dot0": 0.2,
                            "x0": 0.5, "y0": 0.5, "alpha0": 0.3}


def variations(sc: Scenario, runs: int, seed: int, mismatch: float = 0.1,
               start_spread: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(s0 (runs, 8), plant parameters (runs, 5)) for a study; see the module docstring
    and :data:`SPREAD`."""
    p0 = sc.params
    s0 = np.repeat(sc.s0[None], runs, 0)
    pp = np.repeat(p0.as_array()[None], runs, 0)
    u = uniforms(seed, runs, 7)  # m, R, Ix factors; four start perturbations
    f = 1 - mismatch + 2 * mismatch * u[:, :3]
    z = (2 * u[:, 3:] - 1) * start_spread
    for i in range(runs):
        p = p0.replace(m=p0.m * f[i, 0], R=p0.R * f[i, 1], Ix=p0.Ix * f[i, 2])
        pp[i] = p.as_array()
    s0[:, SB] += SPREAD["beta0"] * z[:, 0]
    if sc.task.name == "balance":
        s0[:, SAD] *= 1.0 + SPREAD["alpha_dot0"] * z[:, 1]
        if sc.notes.get("gamma_dot0"):  # it was the steady turn: keep it one
            s0[:, SGD] = steady_turn_gamma_dot(p0, s0[:, SB], s0[:, SAD])
        else:
            s0[:, SGD] *= 1.0 + SPREAD["gamma_dot0"] * z[:, 2]
    else:
        s0[:, SX] += SPREAD["x0"] * z[:, 1]
        s0[:, SY] += SPREAD["y0"] * z[:, 2]
        s0[:, SA] += SPREAD["alpha0"] * z[:, 3]
    return s0, pp


def _pct(x: np.ndarray) -> dict:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"p50": None, "p90": None, "max": None}
    return {"p50": float(np.percentile(x, 50)), "p90": float(np.percentile(x, 90)),
            "max": float(x.max())}


def robustness(task: str, controller: str = "improved", *, runs: int = 100, seed: int = 0,
               overrides: dict | None = None, mismatch: float = 0.1,
               rate_fraction: float = 0.5, chunk: int = 20000,
               progress: bool = False) -> dict:
    """Run a Monte Carlo robustness study and return its summary (a JSON-able dict).

    ``overrides`` are scenario keys (as ``--set``); ``realism`` defaults to ``"paper"``.
    Runs go in chunks of ``chunk`` through :func:`gyrover.distributed.run_batch`.
    """
    if runs < 1:
        raise ValueError("runs must be at least 1")
    if not 0 <= mismatch < 1:
        raise ValueError("mismatch must lie in [0, 1)")
    ov = {"realism": "paper", **(overrides or {})}
    sc = load_scenario(task, controller, overrides=ov)
    kw = batch_kwargs(sc)
    kw["ctrl_params"] = kw.pop("plant_params")  # the controller keeps the nominal model
    s0, pp = variations(sc, runs, seed, mismatch)
    seeds = seed_for(seed, np.arange(runs))
    r = run_batch(sc.controller, s0, chunk_size=chunk, seeds=seeds, progress=progress,
                  description=f"{task}/{controller}", plant_params=pp, **kw)
    cat = {f: getattr(r, f) for f in ("final_state", "fell", "max_abs_lean_error",
                                      "time_to_goal")}
    fell = cat["fell"]
    fs = cat["final_state"]
    ok = success(sc, r)
    extra: dict = {"criterion": criterion(sc, sc.sim.duration)}
    if task == "balance":
        # how far the rates came down: Prop. 1 claims alpha_dot, gamma_dot -> 0, the
        # improved law keeps a floor wheel rate (reported, not part of the criterion)
        e_end = np.abs(fs[:, SB] - math.pi / 2)
        ad_ratio = np.abs(fs[:, SAD]) / np.maximum(np.abs(s0[:, SAD]), 1e-12)
        gd_ratio = np.abs(fs[:, SGD]) / np.maximum(np.abs(s0[:, SGD]), 1e-12)
        extra |= {"final_lean_error": _pct(e_end), "final_alpha_dot_ratio": _pct(ad_ratio),
                  "final_gamma_dot_ratio": _pct(gd_ratio),
                  f"rates_below_{rate_fraction:g}_of_start": int(
                      (ok & (ad_ratio < rate_fraction) & (gd_ratio < rate_fraction)).sum())}
    else:
        reached = ~np.isnan(cat["time_to_goal"])
        extra |= {"reached": int(reached.sum()), "time_to_goal": _pct(cat["time_to_goal"])}
    return {
        "task": task, "controller": controller, "runs": runs, "seed": seed,
        "realism": sc.values.get("realism", "ideal"), "mismatch": mismatch,
        "duration": sc.sim.duration, "control_period": sc.sim.control_period,
        "success": int(ok.sum()), "success_rate": float(ok.mean()), "fell": int(fell.sum()),
        "max_abs_lean_error": _pct(cat["max_abs_lean_error"]), **extra,
    }
