"""Env-steps per second of the Gymnasium vector environments (gyrover.interop.gym_env).

    python benchmarks/gym_vector.py                 # 1000 envs x 200 steps per row
    python benchmarks/gym_vector.py --envs 1000 --steps 500 --json gym.json
    python benchmarks/gym_vector.py --id gyrover/Stand-v0   # the full robot's rows only

An *env-step* is one environment advancing one control period (10 ms for the disk's envs,
5 ms with realism = paper; 2 ms and 10 ms for the full robot's Stand-v0, 1 ms with
realism = paper: the estimators' trackers diverge at longer periods; the action held
while the plant is integrated by RK4 sub-steps of at most ``max_step``), with its
observation, reward, termination and truncation, and next-step autoreset; the actions are
random (a Balance env falls and is reset now and then; a Stand env under random tilt
torques soon ends by its tilt-rate check). Wall time is what a user waits;
CPU time (all threads of the process) is what the step costs, which a loaded machine
distorts less. Rows: the default
``max_step = 1 ms`` (10 RK4 sub-steps per env-step) and ``max_step = 10 ms`` (one RK4 step
per env-step), with realism = ideal, obs = state; and realism = paper, obs = sensors; then
Stand-v0 (the full robot: 14 mechanical states and the robot's end checks, RK4 at
0.25 ms). The ``step``
column says how :class:`gyrover.engine.step.BatchStep` steps the envs (SIMD ``lanes`` on
the ideal torque robot, else ``per-run``) and on how many threads. Each
row is timed after a warm-up that compiles (or loads) the step and resets the envs; the
random actions are drawn before timing. Prints one Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium as gym
import numpy as np

import gyrover.interop.gym_env  # noqa: F401  (registers the ids)

_VM = gym.envs.registration.VectorizeMode
VEC = getattr(_VM, "VECTOR_ENTRY_POINT", None) or _VM.VECTOR_BASED


def measure(env_id: str, n: int, steps: int, **kw) -> dict:
    env = gym.make_vec(env_id, num_envs=n, vectorization_mode=VEC, **kw)
    rng = np.random.default_rng(0)
    hi = env.single_action_space.high
    acts = rng.uniform(-0.2, 0.2, size=(steps, n, 2)) * hi
    env.reset(seed=0)
    bs = env.unwrapped._core.bs
    step = ("lanes" if bs.lanes else "per-run") + f", {bs.threads} thr"
    for a in acts[:5]:  # warm-up: compile or load, first calls
        env.step(a)
    resets = 0
    t0, c0 = time.perf_counter(), time.process_time()
    for a in acts:
        _, _, te, tr, _ = env.step(a)
        resets += int(np.count_nonzero(te | tr))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    env.close()
    return {"env": env_id, "num_envs": n, "steps": steps, "wall_s": wall, "cpu_s": cpu,
            "env_steps_per_s": n * steps / wall, "env_steps_per_cpu_s": n * steps / cpu,
            "episode_ends": resets, "step": step, **kw}


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--json", help="write the rows to this file")
    ap.add_argument("--id", action="append", help="only the rows of this env id "
                    "(repeatable; default every row)")
    a = ap.parse_args()
    rows = []
    cases = [
        ("gyrover/Balance-v0", dict(max_step=1e-3)),
        ("gyrover/Balance-v0", dict(max_step=1e-2)),
        ("gyrover/Position-v0", dict(max_step=1e-3)),
        ("gyrover/Position-v0", dict(max_step=1e-2)),
        # realism = paper at its 5 ms default (its encoder tracker diverges at 10 ms)
        ("gyrover/Balance-v0", dict(control_period=5e-3, max_step=1e-3, realism="paper",
                                    obs="sensors")),
        # the full robot at its defaults (2 ms env step, RK4 at 0.25 ms), and at 10 ms
        ("gyrover/Stand-v0", dict(control_period=2e-3, max_step=2.5e-4)),
        ("gyrover/Stand-v0", dict(control_period=1e-2, max_step=2.5e-4)),
        ("gyrover/Stand-v0", dict(control_period=1e-3, max_step=2.5e-4, realism="paper",
                                  obs="estimate")),
    ]
    load0 = os.getloadavg()[0]
    for env_id, kw in cases:
        if a.id and env_id not in a.id:
            continue
        kw = {"control_period": 0.01, **kw}
        rows.append(measure(env_id, a.envs, a.steps, **kw))
    print(f"machine: {_cpu()}, {os.cpu_count()} cores, load average {load0:.2f} before, "
          f"{os.getloadavg()[0]:.2f} after; {a.envs} envs x {a.steps} steps per row\n")
    print("| env | realism / obs | step | env step [s] | max_step [s] | RK4 sub-steps | "
          "wall [s] | env-steps/s | CPU [s] | env-steps per CPU-second | episode ends |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        sub = round(r["control_period"] / r["max_step"])
        print(f"| {r['env']} | {r.get('realism', 'ideal')} / {r.get('obs', 'state')} | "
              f"{r['step']} | {r['control_period']:g} | {r['max_step']:g} | {sub} | "
              f"{r['wall_s']:.3f} | "
              f"{r['env_steps_per_s'] / 1e6:.3f} M | {r['cpu_s']:.3f} | "
              f"{r['env_steps_per_cpu_s'] / 1e6:.3f} M | {r['episode_ends']} |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=2, allow_nan=False)


if __name__ == "__main__":
    main()
