"""gyrover: reference implementation of the Gyrover single-wheel robot (Ou & Xu).

Modules follow the paper: :mod:`gyrover.model` (Sec. 3, eqs. 1-6, 16-18),
:mod:`gyrover.derivation` (independent Kane derivation), :mod:`gyrover.control`
(Props. 1-3 and improved laws), :mod:`gyrover.sim` (integration, sampling, falls),
:mod:`gyrover.studies` (batch studies), :mod:`gyrover.report` (Sec. 7 and the report),
:mod:`gyrover.cli`;
:mod:`gyrover.interop` (python-control: ``gyrover.linearize``, ``gyrover.iosys``).
"""

__version__ = "0.1.0"
__all__ = ["Params", "SteadyMotionError", "__version__", "linearize", "iosys"]

def __getattr__(name: str):
    # loaded when first used: ``gyrover --help`` and the Gymnasium hook import neither
    # numpy nor python-control
    if name == "Params":
        from .params import Params

        return Params
    if name == "SteadyMotionError":
        from .errors import SteadyMotionError

        return SteadyMotionError
    if name == "linearize":
        from .interop.linearize import linearize

        return linearize
    if name == "iosys":
        from .interop.iosys import iosys

        return iosys
    raise AttributeError(f"module 'gyrover' has no attribute {name!r}")

# the Gymnasium ids: registered now if gymnasium is imported, else when it is (a one-shot
# import hook; gymnasium is not imported here)
from .interop._registry import install_import_hook as _install_import_hook  # noqa: E402

_install_import_hook()
