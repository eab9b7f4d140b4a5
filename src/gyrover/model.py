"""The Gyrover plant: a disk rolling without slip on a plane (paper Sec. 3).

Specification
-------------
Generalised coordinates ``q = [alpha, beta, gamma]`` (the paper's alpha: heading of the
contact line from the X axis; beta: lean, angle from Z to the spin axis, upright at
pi/2, in (0, pi); gamma: rolling angle). Frames and signs are those of
``shared/paper/conventions.md``.

Simulation state (8 components, :data:`STATE_NAMES`)::

    s = [x, y, alpha, beta, gamma, alpha_dot, beta_dot, gamma_dot]

where ``(x, y)`` is the contact point A (eq. 16, corrected). Inputs:

* torque model, eq. (1): ``u = [u1, u2]``, steering torque on alpha and drive torque on gamma;
* velocity-command model, eq. (18): ``u = [u_alpha, u_gamma]`` = commanded
  ``alpha_dot, gamma_dot``, tracked exactly (in that model the state slots
  ``alpha_dot, gamma_dot`` are held at the last command).

Equations (general I_z; the paper's print is the case I_z = 2 I_x)::

    M11 = Ix sin^2 b + (Iz + m R^2) cos^2 b      M13 = (Iz + m R^2) cos b
    M22 = Ix + m R^2                             M33 = Iz + m R^2
    N1  = (Iz - Ix + m R^2) sin 2b ad bd + Iz sin b bd gd
    N2  = -m g R cos b - (Iz + m R^2) sin b ad gd - (Iz - Ix + m R^2) cos b sin b ad^2
    N3  = (Iz + 2 m R^2) sin b ad bd

The determinant of the alpha-gamma block is M_rho = Ix (Iz + m R^2) sin^2 b, positive
for 0 < beta < pi.

Two layers
----------
The ``*_k`` functions are kernels (see :mod:`gyrover._jit`): component-first arrays,
shared by the numpy and the numba engines. The public functions take and return arrays
with a *leading* batch dimension, ``q`` of shape ``(..., 3)``.
"""

from __future__ import annotations

import numpy as np

from ._jit import kernel
from .elementary import sincos_k
from .params import P_G, P_IX, P_IZ, P_M, P_R, Params

__all__ = [
    "STATE_NAMES",
    "sincos_k",
    "B",
    "mass_matrix",
    "nonlinear_terms",
    "forward_dynamics",
    "com_velocity",
    "contact_point",
    "centre_point",
    "contact_velocity",
    "energy",
    "reduced_coefficients",
    "lean_acceleration",
    "cancel_nonlinear",
    "decouple",
    "computed_torque",
    "reduced_dynamics",
    "velocity_model",
    "phys_array",
]

STATE_NAMES: tuple[str, ...] = (
    "x", "y", "alpha", "beta", "gamma", "alpha_dot", "beta_dot", "gamma_dot",
)
#: Indices of the state components in ``s`` (and of their rates in ``ds``).
SX, SY, SA, SB, SG, SAD, SBD, SGD = range(8)
N_STATE = len(STATE_NAMES)
#: Indices of the inputs in ``u``: the one on alpha (steering torque u1 of eq. 1, or the
#: commanded rate u_alpha of eq. 18) and the one on gamma (drive torque u2, or u_gamma).
UA, UG = 0, 1
#: Input matrix B of eq. (1): u1 acts on alpha, u2 on gamma.
B: np.ndarray = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
B.setflags(write=False)


# --------------------------------------------------------------------------- kernels
# sin and cos: gyrover.elementary.sincos_k (re-exported here; it lived here first).


# The ``*_s_k`` kernels take the physical parameters as scalars (m, R, Ix, Iz, g) and
# sin/cos of beta precomputed: no array argument, so a compiled loop over runs inlines
# and vectorises them (the lane engine of gyrover.batch); the array kernels below call
# them, so every engine executes the same operations in the same order.
@kernel
def mass_terms_s_k(m, R, Ix, Iz, sb, cb):
    """(M11, M13, M22, M33) from scalar parameters and sb = sin(beta), cb = cos(beta)."""
    J = Iz + m * R * R
    return Ix * sb * sb + J * cb * cb, J * cb, Ix + m * R * R, J


@kernel
def mass_terms_sc_k(p, sb, cb):
    """(M11, M13, M22, M33) from sb = sin(beta), cb = cos(beta)."""
    return mass_terms_s_k(p[P_M], p[P_R], p[P_IX], p[P_IZ], sb, cb)


@kernel
def mass_terms_k(p, beta):
    """Entries (M11, M13, M22, M33) of M(q), eq. (1)."""
    sb, cb = sincos_k(beta)
    return mass_terms_sc_k(p, sb, cb)


@kernel
def nonlinear_terms_sc_k(p, sb, cb, ad, bd, gd):
    """(N1, N2, N3) from sb = sin(beta), cb = cos(beta)."""
    return nonlinear_terms_s_k(p[P_M], p[P_R], p[P_IX], p[P_IZ], p[P_G], sb, cb, ad, bd, gd)


@kernel
def nonlinear_terms_s_k(m, R, Ix, Iz, g, sb, cb, ad, bd, gd):
    """(N1, N2, N3) from scalar parameters and sb, cb."""
    mR2 = m * R * R
    K = Iz - Ix + mR2
    n1 = K * 2.0 * sb * cb * ad * bd + Iz * sb * bd * gd
    n2 = -m * g * R * cb - (Iz + mR2) * sb * ad * gd - K * cb * sb * ad * ad
    n3 = (Iz + 2.0 * mR2) * sb * ad * bd
    return n1, n2, n3


@kernel
def nonlinear_terms_k(p, beta, ad, bd, gd):
    """Entries (N1, N2, N3) of N(q, qd), eq. (1)."""
    sb, cb = sincos_k(beta)
    return nonlinear_terms_sc_k(p, sb, cb, ad, bd, gd)


@kernel
def reduced_coefficients_k(p):
    """(G_m, I_m, J_m) of eq. (6), general I_z."""
    return reduced_coefficients_s_k(p[P_M], p[P_R], p[P_IX], p[P_IZ], p[P_G])


@kernel
def reduced_coefficients_s_k(m, R, Ix, Iz, g):
    """(G_m, I_m, J_m) of eq. (6) from scalar parameters."""
    mR2 = m * R * R
    inv_M22 = 1.0 / (Ix + mR2)
    return m * g * R * inv_M22, (Iz - Ix + mR2) * inv_M22, (Iz + mR2) * inv_M22


@kernel
def lean_acceleration_sc_k(Gm, Im, Jm, sb, cb, ad, gd):
    """beta_ddot of eq. (6) from the reduced coefficients and sb, cb."""
    return -Gm * cb - Im * cb * sb * ad * ad - Jm * sb * ad * gd


@kernel
def lean_acceleration_k(p, beta, ad, gd):
    """beta_ddot of eq. (6) (corrected: alpha_dot is squared in the I_m term)."""
    Gm, Im, Jm = reduced_coefficients_k(p)
    sb, cb = sincos_k(beta)
    return lean_acceleration_sc_k(Gm, Im, Jm, sb, cb, ad, gd)


@kernel
def accelerations_sc_k(p, sb, cb, ad, bd, gd, u1, u2):
    """:func:`accelerations_k` from sb = sin(beta), cb = cos(beta)."""
    return accelerations_s_k(p[P_M], p[P_R], p[P_IX], p[P_IZ], p[P_G], sb, cb, ad, bd, gd, u1, u2)


@kernel
def accelerations_s_k(m, R, Ix, Iz, g, sb, cb, ad, bd, gd, u1, u2):
    """:func:`accelerations_k` from scalar parameters and sb, cb."""
    M11, M13, M22, M33 = mass_terms_s_k(m, R, Ix, Iz, sb, cb)
    n1, n2, n3 = nonlinear_terms_s_k(m, R, Ix, Iz, g, sb, cb, ad, bd, gd)
    f1 = n1 + u1
    f3 = n3 + u2
    inv_det = 1.0 / (M11 * M33 - M13 * M13)
    return (M33 * f1 - M13 * f3) * inv_det, n2 * (1.0 / M22), (M11 * f3 - M13 * f1) * inv_det


@kernel
def accelerations_k(p, beta, ad, bd, gd, u1, u2):
    """Solve eq. (1) for (alpha_ddot, beta_ddot, gamma_ddot) with torques (u1, u2)."""
    sb, cb = sincos_k(beta)
    return accelerations_sc_k(p, sb, cb, ad, bd, gd, u1, u2)


@kernel
def computed_torque_sc_k(p, sb, cb, ad, bd, gd, u5, u6):
    """:func:`computed_torque_k` from sb = sin(beta), cb = cos(beta)."""
    return computed_torque_s_k(p[P_M], p[P_R], p[P_IX], p[P_IZ], p[P_G], sb, cb, ad, bd, gd, u5, u6)


@kernel
def computed_torque_s_k(m, R, Ix, Iz, g, sb, cb, ad, bd, gd, u5, u6):
    """:func:`computed_torque_k` from scalar parameters and sb, cb."""
    M11, M13, M22, M33 = mass_terms_s_k(m, R, Ix, Iz, sb, cb)
    n1, n2, n3 = nonlinear_terms_s_k(m, R, Ix, Iz, g, sb, cb, ad, bd, gd)
    u3 = M11 * u5 + M13 * u6
    u4 = M13 * u5 + M33 * u6
    return u3 - n1, u4 - n3


@kernel
def computed_torque_k(p, beta, ad, bd, gd, u5, u6):
    """Torques (u1, u2) that give alpha_ddot = u5, gamma_ddot = u6 (inverse of eqs. 3-5)."""
    sb, cb = sincos_k(beta)
    return computed_torque_sc_k(p, sb, cb, ad, bd, gd, u5, u6)


@kernel
def torque_rates_s_k(m, R, Ix, Iz, g, alpha, beta, ad, bd, gd, u1, u2):
    """(x_dot, y_dot, alpha_ddot, beta_ddot, gamma_ddot) of the torque model, scalar form."""
    sa, ca = sincos_k(alpha)
    sb, cb = sincos_k(beta)
    aa, bb, gg = accelerations_s_k(m, R, Ix, Iz, g, sb, cb, ad, bd, gd, u1, u2)
    return R * gd * ca, R * gd * sa, aa, bb, gg


@kernel
def torque_deriv_k(p, s, u, ds):
    """ds/dt of the 8-state under torques u (eq. 1 with the contact kinematics eq. 17)."""
    xd, yd, aa, bb, gg = torque_rates_s_k(p[P_M], p[P_R], p[P_IX], p[P_IZ], p[P_G], s[SA],
                                          s[SB], s[SAD], s[SBD], s[SGD], u[UA], u[UG])
    ds[SX] = xd
    ds[SY] = yd
    ds[SA] = s[SAD]
    ds[SB] = s[SBD]
    ds[SG] = s[SGD]
    ds[SAD] = aa
    ds[SBD] = bb
    ds[SGD] = gg


@kernel
def velocity_deriv_k(p, s, u, ds):
    """ds/dt of the 8-state under rate commands u = (u_alpha, u_gamma), eq. (18)."""
    R = p[P_R]
    sa, ca = sincos_k(s[SA])
    ds[SX] = R * u[UG] * ca
    ds[SY] = R * u[UG] * sa
    ds[SA] = u[UA]
    ds[SB] = s[SBD]
    ds[SG] = u[UG]
    ds[SAD] = 0.0 * s[SAD]
    ds[SBD] = lean_acceleration_k(p, s[SB], u[UA], u[UG])
    ds[SGD] = 0.0 * s[SGD]


@kernel
def energy_k(p, beta, ad, bd, gd):
    """Total energy T + U, with T = qd^T M qd / 2 and U = m g R sin(beta)."""
    sb, cb = sincos_k(beta)
    M11, M13, M22, M33 = mass_terms_sc_k(p, sb, cb)
    T = 0.5 * (M11 * ad * ad + 2.0 * M13 * ad * gd + M22 * bd * bd + M33 * gd * gd)
    return T + p[P_M] * p[P_G] * p[P_R] * sb


# ------------------------------------------------------------------ public array API
def phys_array(params: Params | np.ndarray) -> np.ndarray:
    """Physical parameters as a component-first array: shape (5,) or (5, ...).

    ``params`` is a :class:`Params` or an array of shape (..., 5) (one row per run).
    """
    if isinstance(params, Params):
        return params.as_array()
    arr = np.asarray(params, dtype=float)
    if arr.shape[-1] != 5:
        raise ValueError(f"parameter array must have last dimension 5, got shape {arr.shape}")
    return np.moveaxis(arr, -1, 0)


def _split(x: np.ndarray, n: int, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (n,):
        raise ValueError(f"{name} must have shape (..., {n}), got {x.shape}")
    return np.moveaxis(x, -1, 0)


def _p(params: Params | np.ndarray, like: np.ndarray) -> np.ndarray:
    p = phys_array(params)
    return p.reshape(p.shape + (1,) * (like.ndim - p.ndim)) if p.ndim < like.ndim else p


def mass_matrix(params: Params | np.ndarray, q: np.ndarray) -> np.ndarray:
    """Inertia matrix M(q) of eq. (1), shape (..., 3, 3)."""
    qc = _split(q, 3, "q")
    M11, M13, M22, M33 = mass_terms_k(_p(params, qc[1]), qc[1])
    z = np.zeros(np.broadcast(M11, M22).shape)
    M11, M13, M22, M33 = (np.broadcast_to(v, z.shape) for v in (M11, M13, M22, M33))
    return np.stack(
        [np.stack([M11, z, M13], -1), np.stack([z, M22, z], -1), np.stack([M13, z, M33], -1)], -2
    )


def nonlinear_terms(params: Params | np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Nonlinear terms N(q, qd) of eq. (1) (gravity, Coriolis, gyroscopic), shape (..., 3)."""
    qc, qdc = _split(q, 3, "q"), _split(qd, 3, "qd")
    return np.stack(nonlinear_terms_k(_p(params, qc[1]), qc[1], qdc[0], qdc[1], qdc[2]), -1)


def forward_dynamics(
    params: Params | np.ndarray, q: np.ndarray, qd: np.ndarray, u: np.ndarray
) -> np.ndarray:
    """Accelerations q_ddot solving M q_ddot = N + B u, eq. (1); u = [u1, u2] torques."""
    qc, qdc, uc = _split(q, 3, "q"), _split(qd, 3, "qd"), _split(u, 2, "u")
    acc = accelerations_k(_p(params, qc[1]), qc[1], qdc[0], qdc[1], qdc[2], uc[0], uc[1])
    return np.stack(np.broadcast_arrays(*acc), -1)


def com_velocity(params: Params | np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Velocity (X_dot, Y_dot) of the disk centre, eq. (2), shape (..., 2)."""
    qc, qdc = _split(q, 3, "q"), _split(qd, 3, "qd")
    R = _p(params, qc[1])[1]
    a, b = qc[0], qc[1]
    ad, bd, gd = qdc
    xd = R * (gd * np.cos(a) + ad * np.cos(a) * np.cos(b) - bd * np.sin(a) * np.sin(b))
    yd = R * (gd * np.sin(a) + ad * np.sin(a) * np.cos(b) + bd * np.cos(a) * np.sin(b))
    return np.stack([xd, yd], -1)


def contact_point(params: Params | np.ndarray, centre_xy: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Contact point A from the centre (X, Y), eq. (16) corrected:
    ``x_a = X - R sin(alpha) cos(beta)``, ``y_a = Y + R cos(alpha) cos(beta)``."""
    c, qc = _split(centre_xy, 2, "centre_xy"), _split(q, 3, "q")
    R = _p(params, qc[1])[1]
    a, b = qc[0], qc[1]
    return np.stack([c[0] - R * np.sin(a) * np.cos(b), c[1] + R * np.cos(a) * np.cos(b)], -1)


def centre_point(params: Params | np.ndarray, contact_xy: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Disk centre (X, Y) from the contact point A (inverse of :func:`contact_point`)."""
    c, qc = _split(contact_xy, 2, "contact_xy"), _split(q, 3, "q")
    R = _p(params, qc[1])[1]
    a, b = qc[0], qc[1]
    return np.stack([c[0] + R * np.sin(a) * np.cos(b), c[1] - R * np.cos(a) * np.cos(b)], -1)


def contact_velocity(params: Params | np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Velocity of the contact point A, eq. (17): (R gd cos a, R gd sin a)."""
    qc, qdc = _split(q, 3, "q"), _split(qd, 3, "qd")
    R = _p(params, qc[1])[1]
    return np.stack([R * qdc[2] * np.cos(qc[0]), R * qdc[2] * np.sin(qc[0])], -1)


def energy(params: Params | np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Total mechanical energy (kinetic + potential, zero potential at beta = 0), shape (...)."""
    qc, qdc = _split(q, 3, "q"), _split(qd, 3, "qd")
    return energy_k(_p(params, qc[1]), qc[1], qdc[0], qdc[1], qdc[2])


def reduced_coefficients(params: Params | np.ndarray) -> tuple:
    """(G_m, I_m, J_m) of eq. (6) for general I_z."""
    return reduced_coefficients_k(phys_array(params))


def lean_acceleration(
    params: Params | np.ndarray, beta: np.ndarray, alpha_dot: np.ndarray, gamma_dot: np.ndarray
) -> np.ndarray:
    """beta_ddot from the second row of eq. (6) (also of eqs. 4, 5, 18), corrected."""
    b = np.asarray(beta, dtype=float)
    return lean_acceleration_k(_p(params, b), b, np.asarray(alpha_dot), np.asarray(gamma_dot))


def cancel_nonlinear(
    params: Params | np.ndarray, q: np.ndarray, qd: np.ndarray, u: np.ndarray
) -> np.ndarray:
    """Eq. (3) solved for (u3, u4): ``u3 = u1 + N1``, ``u4 = u2 + N3``."""
    n = nonlinear_terms(params, q, qd)
    u = np.asarray(u, dtype=float)
    return np.stack([u[..., 0] + n[..., 0], u[..., 1] + n[..., 2]], -1)


def decouple(params: Params | np.ndarray, q: np.ndarray, u34: np.ndarray) -> np.ndarray:
    """Eq. (5): (u5, u6) = inverse of the alpha-gamma block of M applied to (u3, u4)."""
    M = mass_matrix(params, q)
    M11, M13, M33 = M[..., 0, 0], M[..., 0, 2], M[..., 2, 2]
    rho = M11 * M33 - M13**2
    u34 = np.asarray(u34, dtype=float)
    u3, u4 = u34[..., 0], u34[..., 1]
    return np.stack([(M33 * u3 - M13 * u4) / rho, (-M13 * u3 + M11 * u4) / rho], -1)


def computed_torque(
    params: Params | np.ndarray, q: np.ndarray, qd: np.ndarray, u56: np.ndarray
) -> np.ndarray:
    """Torques u = [u1, u2] that realise alpha_ddot = u5, gamma_ddot = u6 (eqs. 3-5 inverted)."""
    qc, qdc, vc = _split(q, 3, "q"), _split(qd, 3, "qd"), _split(u56, 2, "u56")
    out = computed_torque_k(_p(params, qc[1]), qc[1], qdc[0], qdc[1], qdc[2], vc[0], vc[1])
    return np.stack(np.broadcast_arrays(*out), -1)


def reduced_dynamics(
    params: Params | np.ndarray, q: np.ndarray, qd: np.ndarray, u56: np.ndarray
) -> np.ndarray:
    """Accelerations of eq. (6): (alpha_ddot, beta_ddot, gamma_ddot) = (u5, beta_ddot, u6)."""
    qc, qdc, vc = _split(q, 3, "q"), _split(qd, 3, "qd"), _split(u56, 2, "u56")
    bdd = lean_acceleration_k(_p(params, qc[1]), qc[1], qdc[0], qdc[2])
    return np.stack(np.broadcast_arrays(vc[0], bdd, vc[1]), -1)


def velocity_model(params: Params | np.ndarray, s: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Time derivative of the 8-state under the velocity-command model, eq. (18).

    ``s`` has shape (..., 8) (:data:`STATE_NAMES`), ``u = [u_alpha, u_gamma]``.
    The returned derivative of the ``alpha_dot``/``gamma_dot`` slots is zero.
    """
    sc, uc = _split(s, 8, "s"), _split(u, 2, "u")
    ds = np.empty((8,) + np.broadcast_shapes(sc.shape[1:], uc.shape[1:]))
    velocity_deriv_k(_p(params, sc[SB]), sc, uc, ds)
    return np.moveaxis(ds, 0, -1)


def torque_model(params: Params | np.ndarray, s: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Time derivative of the 8-state under torques u = [u1, u2], eq. (1) with eq. (17)."""
    sc, uc = _split(s, 8, "s"), _split(u, 2, "u")
    ds = np.empty((8,) + np.broadcast_shapes(sc.shape[1:], uc.shape[1:]))
    torque_deriv_k(_p(params, sc[SB]), sc, uc, ds)
    return np.moveaxis(ds, 0, -1)


__all__ += ["torque_model", "SX", "SY", "SA", "SB", "SG", "SAD", "SBD", "SGD", "N_STATE", "UA",
            "UG"]
