"""SHA-256 digests of a fixed set of closed-loop runs, for tests/data/digests.json.

    python scripts/make_digests.py                  # print the digests (numba engine)
    python scripts/make_digests.py --write          # write tests/data/digests.json
    python scripts/make_digests.py --engine numpy   # the same runs with the numpy engine

Each case is one controller under one realism (ideal or paper) for 3 s at a 1 ms control
period, from fixed random starts and seeds; the digest covers the recorded trajectory
(every 10 ms; rows after a run's fall are blanked, since the engines stop recording a
fallen run at different rows) and every per-run outcome, as little-endian float64 bytes.
The disk's cases: every task with the paper law and the improved one, and the LQR
baseline ``balance/lqr``; the full robot's (keys ``full/...``): the standstill LQR and
the improved position law on the full robot, whose gains (the standstill LQR, the
tracking loop's gain schedule) are designed at run time: their digests cover the
designs' bits too.
The same digests on another CPU mean the same bits (docs/numerics.md);
tests/test_digests.py checks them on whatever machine runs the tests.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from pathlib import Path

import numpy as np

from gyrover import Params
from gyrover._rng import seed_for
from gyrover.control import get_controller
from gyrover.control.balance import steady_turn_gamma_dot
from gyrover.hardware import Realism, build_robot
from gyrover.scenario import load_scenario
from gyrover.sim import BatchResult, simulate_batch

OUT = Path(__file__).resolve().parents[1] / "tests" / "data" / "digests.json"
P = Params()
DURATION = 3.0
N_RUNS = 4

#: (task, controller, realism): every task, the paper law and the improved one, both realisms
CASES: list[tuple[str, str, str]] = [
    (task, name, realism)
    for task, names in (
        ("balance", ("paper", "improved")),
        ("position", ("paper", "improved")),
        ("line", ("paper", "improved")),
        ("route", ("paper", "improved")),
    )
    for name in names
    for realism in ("ideal", "paper")
] + [("balance", "lqr", realism) for realism in ("ideal", "paper")]
#: the full robot's cases (task, controller, realism)
FULL_CASES: list[tuple[str, str, str]] = [
    (task, name, realism) for task, name in (("stand", "lqr"), ("position", "improved"))
    for realism in ("ideal", "paper")
]
N_FULL = 3


def starts(task: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """Random starts near the scenario's start (upright +-0.08 rad, moved and turned)."""
    sc = load_scenario(task, "improved" if task == "route" else "paper")
    s0 = np.repeat(sc.s0[None], n, 0)
    s0[:, 3] += rng.uniform(-0.08, 0.08, n)
    if task == "balance":
        s0[:, 5] = rng.choice([-1, 1], n) * rng.uniform(0.3, 1.0, n)
        s0[:, 7] = [steady_turn_gamma_dot(P, b, a) for b, a in zip(s0[:, 3], s0[:, 5], strict=True)]
    else:
        s0[:, 0] += rng.uniform(-1, 1, n)
        s0[:, 1] += rng.uniform(-1, 1, n)
        s0[:, 2] = rng.uniform(-math.pi, math.pi, n)
    return s0


def run_case(
    task: str,
    name: str,
    realism: str,
    engine: str = "numba",
    case_seed: int = 0,
    duration: float = DURATION,
) -> BatchResult:
    """One case's batch of N_RUNS runs."""
    c = get_controller(task, name)
    sc = load_scenario(task, name)
    rng = np.random.default_rng(1000 + case_seed)
    kw = dict(
        plant_params=P.as_array(),
        gains=c.gain_vector(sc.gains),
        ref=sc.ref,
        distance=sc.task.distance,
        duration=duration,
        control_period=1e-3,
        record_period=1e-2,
        seeds=seed_for(77 + case_seed, np.arange(N_RUNS)),
    )
    if realism != "ideal":
        rb = build_robot(c.plant, Realism.preset(realism))
        kw |= dict(robot=rb, hw_params=rb.hp)
    return simulate_batch(c, starts(task, N_RUNS, rng), engine=engine, **kw)


def run_full_case(task: str, name: str, realism: str, engine: str = "numba",
                  case_seed: int = 0, duration: float = DURATION):
    """One full-robot case: the scenario's start with the lean moved by -0.03, 0, 0.03 rad."""
    from gyrover.full.run import simulate_scenario

    sc = load_scenario(task, name, robot="full",
                       overrides={} if realism == "ideal" else {"realism": realism})
    s0 = np.repeat(sc.s0[None], N_FULL, 0)
    s0[:, 3] += np.linspace(-0.03, 0.03, N_FULL)
    return simulate_scenario(sc, engine, s0=s0, duration=duration,
                             seeds=seed_for(177 + case_seed, np.arange(N_FULL)))


def canonical_full(r) -> list[np.ndarray]:
    """A full robot's result in a fixed layout (rows after a run's end blanked)."""
    tr = np.array(r.trajectory, dtype="<f8")
    for i, n in enumerate(r.n_rows):
        tr[n:, i, :] = np.nan
    out = [tr, np.asarray(r.final_state, "<f8"), np.asarray(r.status, "<f8"),
           np.asarray(r.t_end, "<f8"), np.asarray(r.min_normal_force, "<f8"),
           np.asarray(r.max_friction_use, "<f8"), np.asarray(r.min_distance, "<f8"),
           np.asarray(r.time_to_goal, "<f8"), np.asarray(r.max_abs_lean_error, "<f8")]
    return [np.where(np.isnan(a), np.float64("nan"), a).astype("<f8") for a in out]


def canonical(r: BatchResult) -> list[np.ndarray]:
    """The result's arrays in a fixed layout: float64, little-endian, rows after a fall blanked."""
    tr = np.array(r.trajectory, dtype="<f8")
    t = np.asarray(r.t, dtype="<f8")
    for i in np.flatnonzero(r.fell):
        tr[t > r.t_fall[i], i, :] = np.nan
    out = [
        tr,
        np.asarray(r.final_state, "<f8"),
        np.asarray(r.fell, "<f8"),
        np.asarray(r.t_fall, "<f8"),
        np.asarray(r.max_abs_lean_error, "<f8"),
        np.asarray(r.min_distance, "<f8"),
        np.asarray(r.time_to_goal, "<f8"),
        np.asarray(r.final_input, "<f8"),
    ]
    # one NaN pattern (engines may produce NaNs with different payloads)
    return [np.where(np.isnan(a), np.float64("nan"), a).astype("<f8") for a in out]


def digest(r) -> str:
    h = hashlib.sha256()
    for a in (canonical(r) if isinstance(r, BatchResult) else canonical_full(r)):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def key(task: str, name: str, realism: str) -> str:
    return f"{task}/{name}/{realism}"


def full_key(task: str, name: str, realism: str) -> str:
    return f"full/{task}/{name}/{realism}"


def compute(engine: str = "numba") -> dict[str, str]:
    out = {key(*c): digest(run_case(*c, engine=engine, case_seed=i))
           for i, c in enumerate(CASES)}
    out |= {full_key(*c): digest(run_full_case(*c, engine=engine, case_seed=i))
            for i, c in enumerate(FULL_CASES)}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine", choices=("numba", "numpy"), default="numba")
    ap.add_argument("--write", action="store_true", help=f"write {OUT.relative_to(OUT.parents[2])}")
    a = ap.parse_args(argv)
    d = compute(a.engine)
    text = json.dumps(d, indent=1, sort_keys=True, allow_nan=False) + "\n"
    if a.write:
        OUT.write_text(text)
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
