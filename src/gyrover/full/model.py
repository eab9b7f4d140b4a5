"""The full robot's equations as kernels and as a batch-first array API.

State of the full robot (:data:`FULL_STATE_NAMES`): the disk's 8 components
(:data:`gyrover.model.STATE_NAMES`; x, y the contact point) followed by the mechanism
swing theta, the flywheel tilt beta_a, the flywheel spin gamma_a (relative to the
gimbal) and their rates. Generated kernels: :mod:`gyrover.full.kernels`.
"""

from __future__ import annotations

import numba
import numpy as np

from .._jit import kernel
from ..model import N_STATE, SA, SAD, SB, SBD, SG, SGD, STATE_NAMES, SX, SY, sincos_k
from .kernels import accelerations_k, accelerations_locked_k, contact_force_k, energy_k, momentum_k
from .names import FP_R
from .params import FullParams

__all__ = [
    "FULL_STATE_NAMES", "N_MECH", "S_TH", "S_BA", "S_GA", "S_THD", "S_BAD", "S_GAD",
    "accelerations", "contact_force", "energy", "momentum", "mech_deriv_k", "mech_deriv_locked_k",
    "param_array", "state_from", "deriv", "rhs_compiled",
]

FULL_STATE_NAMES: tuple[str, ...] = (
    *STATE_NAMES, "theta", "beta_a", "gamma_a", "theta_dot", "beta_a_dot", "gamma_a_dot",
)
S_TH, S_BA, S_GA, S_THD, S_BAD, S_GAD = range(N_STATE, N_STATE + 6)  # after the disk's 8
N_MECH = len(FULL_STATE_NAMES)


@kernel
def trig_k(s):
    """sin/cos of beta, theta, beta_a of the state ``s`` (component-first)."""
    sb, cb = sincos_k(s[SB])
    st, ct = sincos_k(s[S_TH])
    sba, cba = sincos_k(s[S_BA])
    return sb, cb, st, ct, sba, cba


@kernel
def _store_k(p, s, a0, a1, a2, a3, a4, a5, ds):
    sa, ca = sincos_k(s[SA])
    R = p[FP_R]
    ds[SX] = R * s[SGD] * ca
    ds[SY] = R * s[SGD] * sa
    ds[SA] = s[SAD]
    ds[SB] = s[SBD]
    ds[SG] = s[SGD]
    ds[SAD] = a0
    ds[SBD] = a1
    ds[SGD] = a2
    ds[S_TH] = s[S_THD]
    ds[S_BA] = s[S_BAD]
    ds[S_GA] = s[S_GAD]
    ds[S_THD] = a3
    ds[S_BAD] = a4
    ds[S_GAD] = a5


@kernel
def mech_deriv_k(p, s, tau_d, tau_t, tau_s, ds):
    """ds/dt of the 14 mechanical states under the three motor torques."""
    sb, cb, st, ct, sba, cba = trig_k(s)
    a0, a1, a2, a3, a4, a5 = accelerations_k(
        p, sb, cb, st, ct, sba, cba, s[SAD], s[SBD], s[SGD], s[S_THD], s[S_BAD], s[S_GAD],
        tau_d, tau_t, tau_s)
    _store_k(p, s, a0, a1, a2, a3, a4, a5, ds)


@kernel
def mech_deriv_locked_k(p, s, tau_d, tau_t, tau_s, ds):
    """:func:`mech_deriv_k` with the tilt joint rigid (s[S_BAD] must be 0; tau_t unused)."""
    sb, cb, st, ct, sba, cba = trig_k(s)
    a0, a1, a2, a3, a4, a5 = accelerations_locked_k(
        p, sb, cb, st, ct, sba, cba, s[SAD], s[SBD], s[SGD], s[S_THD], s[S_BAD], s[S_GAD],
        tau_d, tau_t, tau_s)
    _store_k(p, s, a0, a1, a2, a3, a4, a5, ds)


@kernel
def contact_k(p, s, ds):
    """Contact force (longitudinal, lateral, normal) [N] from the state and its rates."""
    sb, cb, st, ct, sba, cba = trig_k(s)
    return contact_force_k(p, sb, cb, st, ct, sba, cba, s[SAD], s[SBD], s[SGD], s[S_THD],
                           s[S_BAD], s[S_GAD], ds[SAD], ds[SBD], ds[SGD], ds[S_THD], ds[S_BAD],
                           ds[S_GAD])


@kernel
def energy_state_k(p, s):
    """Total energy of the state ``s`` [J]."""
    sb, cb, st, ct, sba, cba = trig_k(s)
    return energy_k(p, sb, cb, st, ct, sba, cba, s[SAD], s[SBD], s[SGD], s[S_THD], s[S_BAD],
                    s[S_GAD])


@kernel
def momentum_state_k(p, s):
    """Flywheel axial momentum h of the state ``s`` [N m s]."""
    sb, cb, st, ct, sba, cba = trig_k(s)
    return momentum_k(p, sb, cb, st, ct, sba, cba, s[SAD], s[SBD], s[SGD], s[S_THD], s[S_BAD],
                      s[S_GAD])


# ------------------------------------------------------------------ array API
def param_array(params: FullParams | np.ndarray) -> np.ndarray:
    """Kernel parameter vector(s), component-first: shape (14,) or (14, ...)."""
    if isinstance(params, FullParams):
        return params.vector()
    a = np.asarray(params, dtype=float)
    if a.shape[-1] != 14:
        raise ValueError(f"full parameter array must have last dimension 14, got {a.shape}")
    return np.moveaxis(a, -1, 0)


def _cols(x, n: int, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (n,):
        raise ValueError(f"{name} must have shape (..., {n}), got {x.shape}")
    return np.moveaxis(x, -1, 0)


def _state(q, u) -> np.ndarray:
    qc, uc = _cols(q, 6, "q"), _cols(u, 6, "u")
    shape = np.broadcast_shapes(qc.shape[1:], uc.shape[1:])
    s = np.zeros((N_MECH,) + shape)
    s[SA:SG + 1], s[SAD:SGD + 1] = qc[:3], uc[:3]
    s[S_TH:S_GA + 1], s[S_THD:S_GAD + 1] = qc[3:], uc[3:]
    return s


def _pp(params, like):
    p = param_array(params)
    return p.reshape(p.shape + (1,) * (like.ndim - p.ndim)) if p.ndim < like.ndim else p


def _deriv(params, q, u, tau, tilt_locked=False):
    s = _state(q, u)
    t = _cols(tau, 3, "tau")
    ds = np.empty(np.broadcast_shapes(s.shape, (N_MECH,) + t.shape[1:]))
    s = np.broadcast_to(s, ds.shape)
    if tilt_locked:
        s = s.copy()
        s[S_BAD] = 0.0
    k = mech_deriv_locked_k if tilt_locked else mech_deriv_k
    k(_pp(params, s[0]), s, t[0], t[1], t[2], ds)
    return s, ds


def state_from(q: np.ndarray, u: np.ndarray, xy: np.ndarray | None = None) -> np.ndarray:
    """The 14-state (:data:`FULL_STATE_NAMES`), batch-last-free: shape (..., 14)."""
    s = _state(q, u)
    if xy is not None:
        s[SX:SY + 1] = _cols(xy, 2, "xy")
    return np.moveaxis(s, 0, -1)


def deriv(params: FullParams | np.ndarray, s: np.ndarray, tau: np.ndarray,
          tilt_locked: bool = False) -> np.ndarray:
    """ds/dt of 14-states ``s`` (..., 14) under torques ``tau`` (..., 3)."""
    sc, t = _cols(s, N_MECH, "s"), _cols(tau, 3, "tau")
    ds = np.empty(np.broadcast_shapes(sc.shape, (N_MECH,) + t.shape[1:]))
    sc = np.array(np.broadcast_to(sc, ds.shape))
    if tilt_locked:
        sc[S_BAD] = 0.0
    k = mech_deriv_locked_k if tilt_locked else mech_deriv_k
    k(_pp(params, sc[0]), sc, t[0], t[1], t[2], ds)
    return np.moveaxis(ds, 0, -1)


def accelerations(params: FullParams | np.ndarray, q: np.ndarray, u: np.ndarray,
                  tau: np.ndarray, tilt_locked: bool = False) -> np.ndarray:
    """Coordinate accelerations, shape (..., 6).

    ``q = (alpha, beta, gamma, theta, beta_a, gamma_a)``, ``u`` their rates, ``tau =
    (tau_d, tau_t, tau_s)`` the drive, tilt and spin torques [N m]. ``tilt_locked``:
    the tilt joint is rigid (beta_a_dot taken as 0; beta_a_ddot returned as 0).
    """
    _, ds = _deriv(params, q, u, tau, tilt_locked)
    return np.moveaxis(np.concatenate([ds[SAD:SGD + 1], ds[S_THD:]]), 0, -1)


def contact_force(params: FullParams | np.ndarray, q: np.ndarray, u: np.ndarray,
                  tau: np.ndarray, tilt_locked: bool = False) -> np.ndarray:
    """Contact force on the wheel (A.x, A.y, N.z) [N], shape (..., 3)."""
    s, ds = _deriv(params, q, u, tau, tilt_locked)
    return np.stack(np.broadcast_arrays(*contact_k(_pp(params, s[0]), s, ds)), -1)


def energy(params: FullParams | np.ndarray, q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Total mechanical energy [J], shape (...)."""
    s = _state(q, u)
    return energy_state_k(_pp(params, s[0]), s)


def momentum(params: FullParams | np.ndarray, q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Flywheel axial momentum h [N m s], shape (...)."""
    s = _state(q, u)
    return momentum_state_k(_pp(params, s[0]), s)



@numba.njit(cache=True, error_model="numpy")
def rhs_compiled(p, s, tau, locked):
    """ds/dt of one 14-state ``s`` under torques ``tau`` (3,), compiled (lazily, cached
    on disk): for adaptive integrators such as scipy's ``solve_ivp``."""
    ds = np.empty(N_MECH)
    if locked:
        mech_deriv_locked_k(p, s, tau[0], tau[1], tau[2], ds)
    else:
        mech_deriv_k(p, s, tau[0], tau[1], tau[2], ds)
    return ds
