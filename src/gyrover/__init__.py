"""gyrover: reference implementation of the Gyrover single-wheel robot (Ou & Xu).

Modules follow the paper: :mod:`gyrover.model` (Sec. 3, eqs. 1-6, 16-18),
:mod:`gyrover.derivation` (independent Kane derivation), :mod:`gyrover.control`
(Props. 1-3 and improved laws), :mod:`gyrover.sim` (integration, sampling, falls),
:mod:`gyrover.experiments` (Sec. 7 scenarios and the report), :mod:`gyrover.cli`.
"""

from .params import Params

__version__ = "0.1.0"
__all__ = ["Params", "__version__"]
