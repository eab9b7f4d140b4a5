"""A random policy on gyrover/Balance-v0, single and vectorised (Gymnasium 1.x).

    python examples/gym_random_policy.py
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import gyrover  # noqa: F401  (registers the environments; either import order works)

env = gym.make("gyrover/Balance-v0", realism="paper", obs="sensors")
obs, info = env.reset(seed=0)
ret, steps = 0.0, 0
while True:
    obs, r, terminated, truncated, info = env.step(env.action_space.sample())
    ret, steps = ret + r, steps + 1
    if terminated or truncated:
        break
print(f"single env: {steps} steps ({info['t']:.2f} s), return {ret:.2f}, "
      f"{'fell' if terminated else 'truncated'}")

mode = getattr(gym.envs.registration.VectorizeMode, "VECTOR_ENTRY_POINT", "vector_based")
venv = gym.make_vec("gyrover/Balance-v0", num_envs=256, vectorization_mode=mode)
obs, info = venv.reset(seed=0)  # env i is seeded 0 + i
ends = 0
for _ in range(500):
    obs, r, te, tr, info = venv.step(venv.action_space.sample())  # one compiled call
    ends += int(np.count_nonzero(te | tr))
print(f"vector env: 256 envs x 500 steps, {ends} episodes ended (autoreset next step)")
venv.close()
