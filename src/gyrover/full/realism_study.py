r"""Variants of one full-robot scenario under ``realism = paper``, side by side.

``python -m gyrover.full.realism_study TASK CONTROLLER DURATION [KEY=VALUE ...]`` runs the
scenario (``robot = full``, ``realism = paper``, seed 0 unless ``--seeds``) once per
variant in one batch (per-run hardware vectors, one engine): the preset itself, then
each ``KEY=VALUE`` group given (comma-separated realism, sensor or full-robot keys,
e.g. ``friction=0 tilt_bias=0,friction=0`` or ``curvature_hold=0,yaw_tilt_share=1``),
and prints how each run ended, when it reached its goal, how close it came to it and its
largest flywheel tilt. The numbers of
docs/full-robot.md's realism section come from::

    python -m gyrover.full.realism_study stand lqr 20 friction=0 tilt_bias=0
    python -m gyrover.full.realism_study position improved 40 \
        curvature_hold=0,yaw_tilt_share=1 --seeds 0,1,2,3
    python -m gyrover.full.realism_study line improved 40 \
        curvature_hold=0,yaw_tilt_share=1 --seeds 0,1,2,3

(``--seeds``: the same variants under each noise seed.)
"""

from __future__ import annotations

import sys

import numpy as np

from .._rng import seed_for
from ..hardware import Realism
from ..model import SG
from ..scenario import load_scenario
from ..tasks.base import GOAL_TOLERANCE
from .params import FullParams
from .robot import FullSensors, build_full_robot, hp_vector
from .run import FullResult, simulate_full

__all__ = ["realism_variants"]


def realism_variants(task: str, controller: str, duration: float,
                     variants: list[dict], engine: str = "numba", seed: int = 0) -> FullResult:
    """Runs of ``task``/``controller`` on the full robot, one per variant: realism keys
    (and :class:`~gyrover.full.robot.FullSensors` keys, and the robot's own
    :class:`~gyrover.full.params.FullParams` keys such as the model loop's
    ``curvature_hold``) over the ``paper`` preset, the noise seeded by ``seed``
    (``engine``: see :func:`gyrover.full.run.simulate_full`)."""
    sc = load_scenario(task, controller, overrides={"realism": "paper", "duration": duration,
                                                    "seed": seed}, robot="full")
    f = sc.full
    g0 = float(sc.s0[SG])
    rb = build_full_robot(f.params, f.onboard, kind=sc.controller.plant, h_comp=f.h_comp,
                          K=f.K, gamma_ref=g0, period=sc.sim.control_period,
                          schedule=f.schedule, realism=f.realism, sensors=f.sensors)
    hps = []
    for v in variants:
        v = dict(v)
        sens = {k: v.pop(k) for k in list(v) if k in FullSensors.model_fields}
        mech = {k: float(v.pop(k)) for k in list(v) if k in FullParams.model_fields}
        hps.append(hp_vector(
            f.params.replace(**mech), spin_on=f.onboard != "none", h_comp=f.h_comp, K=f.K,
            gamma_ref=g0,
            tilt_servo=f.onboard in ("torque", "velocity"), period=sc.sim.control_period,
            schedule=f.schedule, model_view=f.onboard in ("model", "model-torque"),
            realism=Realism.from_values("paper", v), sensors=FullSensors(**sens)))
    n = len(hps)
    s = sc.sim
    return simulate_full(
        sc.controller, rb, np.repeat(sc.s0[None], n, 0), ctrl_params=sc.params.as_array(),
        gains=sc.controller.gain_vector(sc.gains), ref=sc.ref, hw_params=np.array(hps),
        duration=duration, control_period=s.control_period, max_step=s.max_step,
        beta_min=s.beta_min, distance=sc.task.distance,
        goal_tolerance=float(sc.values.get("goal_tolerance") or GOAL_TOLERANCE),
        seeds=np.full(n, seed_for(s.seed, 0)), engine=engine)


def _main(argv: list[str]) -> None:
    seeds = [0]
    if "--seeds" in argv:  # --seeds 0,1,2: the same variants under each noise seed
        i = argv.index("--seeds")
        seeds = [int(x) for x in argv[i + 1].split(",")]
        argv = argv[:i] + argv[i + 2:]
    task, controller, duration = argv[0], argv[1], float(argv[2])
    variants: list[dict] = [{}]
    for group in argv[3:]:
        variants.append(dict(kv.split("=", 1) for kv in group.split(",")))
    for seed in seeds:
        r = realism_variants(task, controller, duration, variants, seed=seed)
        for i, v in enumerate(variants):
            lean = r.column("beta", i) - np.pi / 2
            print(f"seed {seed}, paper {v or ''}: end {r.reason[i]} at {r.t_end[i]:.2f} s, "
                  f"time to goal {r.time_to_goal[i]:.2f} s, closest to the goal "
                  f"{r.min_distance[i]:.3f} m, max |beta_a| "
                  f"{np.abs(r.column('beta_a', i)).max():.3f} rad, max |lean error| "
                  f"{np.abs(lean).max():.3f} rad")


if __name__ == "__main__":
    try:
        _main(sys.argv[1:])
    except (ValueError, IndexError, TypeError) as e:  # bad arguments: one line, exit 2
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"realism_study: {msg}", file=sys.stderr)
        sys.exit(2)
