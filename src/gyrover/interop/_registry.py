"""Gymnasium ids of the gyrover environments, registered without importing the simulator.

``import gyrover`` calls :func:`register_envs` when :mod:`gymnasium` is already imported
(a cheap check: gymnasium is not imported for users who do not use it); importing
:mod:`gyrover.interop.gym_env` registers them too, and
``gymnasium.make("gyrover:gyrover/Balance-v0")`` imports gyrover first.
"""

from __future__ import annotations

__all__ = ["ENV_IDS", "register_envs"]

#: id -> class-name stem in gyrover.interop.gym_env (``<stem>Env``, ``<stem>VectorEnv``).
#: The full robot's ``"gyrover/Stand-v0": "Stand"`` goes here once gyrover.full has a task.
ENV_IDS: dict[str, str] = {
    "gyrover/Balance-v0": "Balance",
    "gyrover/Position-v0": "Position",
    "gyrover/Line-v0": "Line",
}


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` with Gymnasium (idempotent)."""
    from gymnasium.envs.registration import register, registry

    for env_id, stem in ENV_IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=f"gyrover.interop.gym_env:{stem}Env",
                     vector_entry_point=f"gyrover.interop.gym_env:{stem}VectorEnv")
