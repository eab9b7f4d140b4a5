"""Where users already work: python-control (:mod:`.linearize`, :mod:`.iosys`; also as
``gyrover.linearize`` and ``gyrover.iosys``), the LQR comparison (:mod:`.compare`) and
Gymnasium (:mod:`.gym_env`).

Each submodule imports its third-party library itself, so ``import gyrover`` stays light.
"""
