"""Where users already work: python-control (:mod:`.linearize`, :mod:`.iosys`) and
Gymnasium (:mod:`.gym_env`).

Each submodule imports its third-party library itself, so ``import gyrover`` stays light.
"""

from __future__ import annotations

__all__ = ["linearize", "iosys", "SteadyMotionError"]


def __getattr__(name: str):
    if name in ("linearize", "SteadyMotionError"):
        from . import linearize as _lin

        return getattr(_lin, name)
    if name == "iosys":
        from .iosys import iosys

        return iosys
    raise AttributeError(f"module 'gyrover.interop' has no attribute {name!r}")
