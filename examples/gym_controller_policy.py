"""A gyrover control law as the policy of a Gymnasium environment.

Prop. 1 (balance/paper) balances gyrover/Balance-v0 from its observations of kind
"state" (the ideal robot) or "estimate" (the estimator's output on realism=paper);
the improved balance law does the same on the simulated hardware, sampled at 1 ms as it
was designed for (at the environments' default 10 ms it falls: a finding, not a bug of
the environment).

    python examples/gym_controller_policy.py
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import gyrover  # noqa: F401  (registers the environments)
from gyrover.interop.gym_env import ControllerPolicy

for law, kw in (("paper", dict(obs="state")),
                ("improved", dict(obs="estimate", realism="paper", control_period=1e-3))):
    env = gym.make("gyrover/Balance-v0", duration=10.0, **kw)
    obs, _ = env.reset(seed=1)
    policy = ControllerPolicy("balance", law, control_period=env.unwrapped._core.Tc)
    ret = 0.0
    while True:
        obs, r, terminated, truncated, info = env.step(policy(obs)[0])
        ret += r
        if terminated or truncated:
            break
    print(f"{law:9s} {kw}: {'fell' if terminated else 'balanced'} after {info['t']:.2f} s, "
          f"return {ret:.1f}, final lean error {obs[3] - np.pi / 2:+.2e} rad")
