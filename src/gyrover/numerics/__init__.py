"""Off-line numerics whose bits do not depend on the CPU: the small dense linear algebra
of the LQR designs (:mod:`gyrover.numerics.linalg`, :mod:`gyrover.numerics.lqr`) and
the numerical evaluation of symbolic expressions (:mod:`gyrover.numerics.lambdify`).

Everything here is built from IEEE 754 operations applied one at a time, in an order
fixed by the code (element-wise numpy arithmetic, ``sqrt``, comparisons, the project's
own elementary functions); no BLAS, no LAPACK, no reduction whose order a library
chooses. See docs/numerics.md, "Designs".
"""
