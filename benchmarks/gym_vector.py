"""Env-steps per second of the Gymnasium vector environments (gyrover.interop.gym_env).

    python benchmarks/gym_vector.py                 # 1000 envs, 10 ms env step, 2 s
    python benchmarks/gym_vector.py --envs 1000 --steps 500 --json gym.json

An *env-step* is one environment advancing one control period (here 10 ms: the action held
while the plant is integrated by RK4 sub-steps of at most ``max_step``), with its
observation, reward, termination and truncation, and next-step autoreset; the actions are
random (a Balance env falls and is reset now and then). Wall time is what a user waits;
CPU time (all threads of the process) is what the step costs, which a loaded machine
distorts less. Rows: the default
``max_step = 1 ms`` (10 RK4 sub-steps per env-step) and ``max_step = 10 ms`` (one RK4 step
per env-step), with realism = ideal, obs = state; and realism = paper, obs = sensors. The ``step``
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
    a = ap.parse_args()
    rows = []
    cases = [
        ("gyrover/Balance-v0", dict(max_step=1e-3)),
        ("gyrover/Balance-v0", dict(max_step=1e-2)),
        ("gyrover/Position-v0", dict(max_step=1e-3)),
        ("gyrover/Position-v0", dict(max_step=1e-2)),
        ("gyrover/Balance-v0", dict(max_step=1e-3, realism="paper", obs="sensors")),
    ]
    for env_id, kw in cases:
        rows.append(measure(env_id, a.envs, a.steps, control_period=0.01, **kw))
    print(f"machine: {_cpu()}, {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.2f}; env step 10 ms; {a.envs} envs x {a.steps} steps per row\n")
    print("| env | realism / obs | step | max_step [s] | RK4 sub-steps | wall [s] | "
          "env-steps/s | CPU [s] | env-steps per CPU-second |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        sub = round(0.01 / r["max_step"])
        print(f"| {r['env']} | {r.get('realism', 'ideal')} / {r.get('obs', 'state')} | "
              f"{r['step']} | {r['max_step']:g} | {sub} | {r['wall_s']:.3f} | "
              f"{r['env_steps_per_s'] / 1e6:.3f} M | {r['cpu_s']:.3f} | "
              f"{r['env_steps_per_cpu_s'] / 1e6:.3f} M |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=2, allow_nan=False)


if __name__ == "__main__":
    main()
