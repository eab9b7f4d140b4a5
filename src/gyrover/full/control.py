"""Controllers of the full robot: standstill balance by the flywheel tilt, and the task
``stand`` (stay upright at rest, the wheel not rolling).

The balance itself runs on board (:mod:`gyrover.full.robot`: ``onboard_lqr``,
``onboard_nonlinear``); the registered controllers of the task ``stand`` give no outer
command (u = 0) and carry the design weights. :func:`lqr_gain` designs the LQR with
``control.lqr`` on the linearisation of :func:`gyrover.full.linearize.linearize_full`
about the upright at rest, inputs the drive and tilt torques.

``none`` (every task): no inputs at all (on the full robot: no motor torque, the spin
servo off).
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .._jit import kernel
from ..control.base import Controller
from ..model import SX, UA, UG
from .params import FullParams
from .robot import LQR_STATES

__all__ = ["StandGains", "lqr_gain", "closed_loop_eigenvalues", "NoGains", "TrackGains",
           "tracking_schedule"]


class StandGains(BaseModel):
    """LQR weights of the standstill balance: Q diagonal on :data:`LQR_STATES`, R on
    (tau_d, tau_t)."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    q_lean: float = Field(100.0, gt=0, allow_inf_nan=False, description="Q weight on beta - pi/2")
    q_wheel: float = Field(1.0, gt=0, allow_inf_nan=False, description="Q weight on gamma")
    q_swing: float = Field(1.0, gt=0, allow_inf_nan=False, description="Q weight on theta")
    q_tilt: float = Field(1.0, gt=0, allow_inf_nan=False, description="Q weight on beta_a")
    q_rate: float = Field(1.0, gt=0, allow_inf_nan=False, description="Q weight on every rate")
    r_drive: float = Field(1.0, gt=0, allow_inf_nan=False, description="R weight on tau_d")
    r_tilt: float = Field(1.0, gt=0, allow_inf_nan=False, description="R weight on tau_t")


class NoGains(BaseModel):
    """No gains."""

    model_config = ConfigDict(frozen=True, extra="forbid")


@kernel
def _zero_law(t, s, pc, g, ref, cs, u):
    u[UA] = 0.0 * s[SX]
    u[UG] = 0.0 * s[SX]


@kernel
def _no_init(s, pc, g, ref, cs):
    return


def lqr_gain(fp: FullParams, gains: StandGains | None = None) -> np.ndarray:
    """LQR gain K (2 x 9) on :data:`LQR_STATES` for (tau_d, tau_t) = -K dx.

    Raises ``ValueError`` with a locked tilt (the tilt torque is then no input).
    """
    import control

    if fp.tilt_locked:
        raise ValueError("the standstill LQR acts by the flywheel tilt: tilt_locked must be false")
    gains = gains or StandGains()
    A, B = _lateral_system(fp)
    q = [gains.q_lean, gains.q_wheel, gains.q_swing, gains.q_tilt] + [gains.q_rate] * 5
    K, _, _ = control.lqr(A, B, np.diag(q), np.diag([gains.r_drive, gains.r_tilt]))
    return np.asarray(K, dtype=float)


def _lateral_system(fp: FullParams) -> tuple[np.ndarray, np.ndarray]:
    from .linearize import linearize_full

    sys = linearize_full(fp, inputs=("tau_d", "tau_t"))
    idx = [sys.state_labels.index(n) for n in LQR_STATES]
    return sys.A[np.ix_(idx, idx)], sys.B[idx]


class TrackGains(BaseModel):
    """Weights of the gain-scheduled balance-and-steer loop (Q diagonal on
    :data:`gyrover.full.robot.TRACK_STATES`, R on (tau_d, tau_t))."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    q_lean: float = 100.0
    q_swing: float = 1.0
    q_tilt: float = 1.0
    q_yaw: float = 10.0
    q_rate: float = 1.0
    q_wheel: float = 10.0
    q_tilt_rate: float = 1.0
    r_drive: float = 1.0
    r_tilt: float = 1.0
    c_design: float = 0.01  #: yaw friction assumed in the design model [N m s/rad]


def tracking_schedule(fp: FullParams, w: TrackGains | None = None) -> np.ndarray:
    """Gain schedule of the balance-and-steer loop on the wheel-rate grid of
    :mod:`gyrover.full.robot`: per grid point the LQR gain (2 x 8) about straight upright
    rolling at that rate, and the steady-turn sensitivities (beta, theta, beta_a, tau_d,
    tau_t per unit yaw rate; least-squares solution of the linearised equilibrium).

    The design model has a small yaw friction ``c_design`` (at least the robot's): without
    it the vertical angular momentum is an uncontrollable mode at eigenvalue 0 and the
    Riccati equation has no stabilising solution; it also keeps the loop stable when the
    contact does dissipate (``tests/test_full_robot.py``).
    """
    import control

    from .linearize import linearize_full
    from .robot import SCHED_LO, SCHED_N, SCHED_STEP, SCHED_STRIDE, TRACK_STATES

    w = w or TrackGains()
    design = fp.replace(c_yaw=max(fp.c_yaw, w.c_design), tilt_locked=False)
    Q = np.diag([w.q_lean, w.q_swing, w.q_tilt, w.q_yaw, w.q_rate, w.q_wheel, w.q_rate,
                 w.q_tilt_rate])
    R = np.diag([w.r_drive, w.r_tilt])
    out = np.zeros((SCHED_N, SCHED_STRIDE))
    for k in range(SCHED_N):
        om = SCHED_LO + k * SCHED_STEP
        sys = linearize_full(design, {"gamma_dot": om}, inputs=("tau_d", "tau_t"))
        idx = [sys.state_labels.index(n) for n in TRACK_STATES]
        A, B = sys.A[np.ix_(idx, idx)], sys.B[idx]
        K, _, _ = control.lqr(A, B, Q, R)
        rows = [3, 4, 5, 6, 7]  # accelerations of alpha, beta, gamma, theta, beta_a
        Mss = np.column_stack([A[rows][:, 0], A[rows][:, 1], A[rows][:, 2], B[rows]])
        sens = np.linalg.lstsq(Mss, -A[rows][:, 3], rcond=None)[0]
        out[k, :2 * len(TRACK_STATES)] = np.asarray(K).ravel()
        out[k, 2 * len(TRACK_STATES):] = sens
    return out


def closed_loop_eigenvalues(fp: FullParams, K: np.ndarray) -> np.ndarray:
    """Eigenvalues of the linearised standstill loop with (tau_d, tau_t) = -K dx."""
    A, B = _lateral_system(fp)
    return np.linalg.eigvals(A - B @ K)


#: The full robot's controllers (listed in :data:`gyrover.control.registry.CONTROLLERS`):
#: ``stand/lqr``, ``stand/nonlinear`` and ``none`` for every task.
CONTROLLERS: tuple[Controller, ...] = (
    Controller(task="stand", name="lqr", plant="torque", gains=StandGains, law=_zero_law,
               init=_no_init, extra={"robot": "full"},
               describe="full robot: LQR on the drive and tilt torques about the upright at rest"),
    Controller(task="stand", name="nonlinear", plant="torque", gains=StandGains, law=_zero_law,
               init=_no_init, extra={"robot": "full"},
               describe="full robot: the LQR with a saturating (tanh) tilt torque scaled by the "
                        "flywheel's momentum"),
    *(Controller(task=t, name="none", plant="torque", gains=NoGains, law=_zero_law,
                 init=_no_init, describe="no inputs (u = 0)",
                 extra={"robot": "full"} if t == "stand" else {})
      for t in ("balance", "position", "line", "route", "stand")),
)
