"""Gymnasium ids of the gyrover environments, registered without importing the simulator.

Either import order works: ``import gyrover`` calls :func:`register_envs` when
:mod:`gymnasium` is already imported, and otherwise installs :func:`install_import_hook`,
a one-shot import hook that registers the ids as soon as gymnasium is imported (so
``import gyrover`` itself never imports gymnasium: a cheap check, nothing loaded for
users who do not use it). Importing :mod:`gyrover.interop.gym_env` registers them too,
and ``gymnasium.make("gyrover:gyrover/Balance-v0")`` imports gyrover first.

Why a hook and not a package entry point: Gymnasium 1.x has no plugin loader (the
``gymnasium.envs`` entry points of gym 0.26 / Gymnasium 0.2x, ``load_plugin_envs``, were
dropped in 1.0; the installed 1.4's ``gymnasium/envs/registration.py`` reads no entry
points), so an entry point declared in pyproject.toml would not be read.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys
from types import ModuleType
from typing import Any

__all__ = ["ENV_IDS", "register_envs", "install_import_hook"]

#: id -> class-name stem in gyrover.interop.gym_env (``<stem>Env``, ``<stem>VectorEnv``).
ENV_IDS: dict[str, str] = {
    "gyrover/Balance-v0": "Balance",
    "gyrover/Position-v0": "Position",
    "gyrover/Line-v0": "Line",
    "gyrover/Stand-v0": "Stand",  # the full robot (gyrover.full), task stand
}


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` with Gymnasium (idempotent)."""
    from gymnasium.envs.registration import register, registry

    for env_id, stem in ENV_IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=f"gyrover.interop.gym_env:{stem}Env",
                     vector_entry_point=f"gyrover.interop.gym_env:{stem}VectorEnv")


class _RegisteringLoader(importlib.abc.Loader):
    """gymnasium's own loader, then :func:`register_envs` once gymnasium is imported."""

    def __init__(self, inner: importlib.abc.Loader) -> None:
        self._inner = inner

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self._inner.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._inner.exec_module(module)
        register_envs()

    def __getattr__(self, name: str) -> Any:  # resource readers etc. of the real loader
        return getattr(self._inner, name)


class _AfterGymnasium(importlib.abc.MetaPathFinder):
    """Finds nothing itself: wraps the loader of ``gymnasium`` the first time it is
    imported, then leaves ``sys.meta_path``."""

    def find_spec(self, fullname: str, path: Any = None, target: Any = None
                  ) -> importlib.machinery.ModuleSpec | None:
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)  # one shot (and the search below skips this finder)
        for finder in sys.meta_path:
            find = getattr(finder, "find_spec", None)
            spec = find(fullname, path, target) if find is not None else None
            if spec is not None:
                if spec.loader is not None and hasattr(spec.loader, "exec_module"):
                    spec.loader = _RegisteringLoader(spec.loader)
                return spec
        return None  # gymnasium is not installed: the import fails as it would


def install_import_hook() -> None:
    """Register the ids when gymnasium is imported later (idempotent; at once if it
    already is)."""
    if "gymnasium" in sys.modules:
        register_envs()
    elif not any(isinstance(f, _AfterGymnasium) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasium())
