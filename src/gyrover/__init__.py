"""gyrover: reference implementation of the Gyrover single-wheel robot (Ou & Xu).

Modules follow the paper: :mod:`gyrover.model` (Sec. 3, eqs. 1-6, 16-18),
:mod:`gyrover.derivation` (independent Kane derivation), :mod:`gyrover.control`
(Props. 1-3 and improved laws), :mod:`gyrover.sim` (integration, sampling, falls),
:mod:`gyrover.experiments` (Sec. 7 scenarios and the report), :mod:`gyrover.cli`;
:mod:`gyrover.interop` (python-control: ``gyrover.linearize``, ``gyrover.iosys``).
"""

import sys as _sys

from .params import Params

__version__ = "0.1.0"
__all__ = ["Params", "__version__", "linearize", "iosys"]


def __getattr__(name: str):
    # python-control is imported only when these are used
    if name == "linearize":
        from .interop.linearize import linearize

        return linearize
    if name == "iosys":
        from .interop.iosys import iosys

        return iosys
    raise AttributeError(f"module 'gyrover' has no attribute {name!r}")


if "gymnasium" in _sys.modules:  # cheap check: register the environments only for its users
    from .interop._registry import register_envs as _register_envs

    _register_envs()
