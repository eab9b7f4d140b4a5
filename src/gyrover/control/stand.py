"""Controllers of the full robot: standstill balance by the flywheel tilt, and the task
``stand`` (stay upright at rest, the wheel not rolling); the gain schedule of its
balance-and-steer loop.

The balance itself runs on board (:mod:`gyrover.full.robot`: ``onboard_lqr``,
``onboard_nonlinear``); the registered controllers of the task ``stand`` give no outer
command (u = 0) and carry the design weights. :func:`lqr_gain` designs the LQR on the
linearisation of :func:`gyrover.full.linearize.linearize_full` about the upright at rest,
inputs the drive and tilt torques; :func:`tracking_schedule` designs one about straight
rolling at each wheel rate of the schedule's grid.

Both designs are made by :func:`gyrover.numerics.lqr.lqr`: fixed-order arithmetic (the
same gain bits on every CPU) and a well-posed problem. Without yaw friction the
vertical angular momentum is conserved (no internal torque changes it): an
uncontrollable mode at eigenvalue 0, on which a Riccati solver's answer is its
rounding. The design removes it (the subspace of zero momentum deviation) and lets a
start's momentum end in the equilibrium that can carry it (``settle``'s default: with
the flywheel spinning, the upright at rest with the gimbal turned; with no spin, a
steady yaw), so K has no term on beta_a while the flywheel spins: a tilted flywheel is
no error to the loop, because the momentum it carries cannot be undone by the robot.

``none`` (every task): no inputs at all (on the full robot: no motor torque, the spin
servo off).
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .._jit import kernel
from ..full.params import FullParams
from ..full.robot import LQR_STATES, SCHED_LO, SCHED_N, SCHED_STEP, SCHED_STRIDE, TRACK_STATES
from ..model import SX, UA, UG
from ..numerics.linalg import solve_min_norm
from ..numerics.lqr import LQRDesignError, LQRResult, lqr
from .base import Controller

__all__ = ["StandGains", "lqr_gain", "lqr_design", "closed_loop_eigenvalues", "NoGains",
           "TrackGains", "tracking_schedule", "LQRDesignError", "CONTROLLERS"]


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


def lqr_design(fp: FullParams, gains: StandGains | None = None) -> LQRResult:
    """The standstill LQR design (module docstring) with its checks' figures.

    Raises ``ValueError`` with a locked tilt (the tilt torque is then no input) and
    :class:`LQRDesignError` (a ``ValueError``) when no stabilising gain exists.
    """
    if fp.tilt_locked:
        raise ValueError("the standstill LQR acts by the flywheel tilt: tilt_locked must be false")
    gains = gains or StandGains()
    A, B = _lateral_system(fp)
    q = [gains.q_lean, gains.q_wheel, gains.q_swing, gains.q_tilt] + [gains.q_rate] * 5
    return lqr(A, B, np.diag(q), np.diag([gains.r_drive, gains.r_tilt]),
               what=f"standstill LQR at flywheel_rate = {fp.flywheel_rate:g} rad/s")


def lqr_gain(fp: FullParams, gains: StandGains | None = None) -> np.ndarray:
    """LQR gain K (2 x 9) on :data:`LQR_STATES` for (tau_d, tau_t) = -K dx
    (:func:`lqr_design`)."""
    return lqr_design(fp, gains).K


def _lateral_system(fp: FullParams) -> tuple[np.ndarray, np.ndarray]:
    from ..full.linearize import linearize_full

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
    c_design: float = 0.0  #: yaw friction added to the robot's in the design model [N m s/rad]


def tracking_schedule(fp: FullParams, w: TrackGains | None = None) -> np.ndarray:
    """Gain schedule of the balance-and-steer loop on the wheel-rate grid of
    :mod:`gyrover.full.robot`: per grid point the LQR gain (2 x 8) about straight upright
    rolling at that rate, and the steady-turn sensitivities (beta, theta, beta_a, tau_d,
    tau_t per unit yaw rate; least-norm solution of the linearised equilibrium).

    The design model has the robot's yaw friction plus ``c_design`` (default 0). Without
    friction the vertical angular momentum is conserved; the design removes it and lets
    it end in the flywheel's tilt, as the standstill design does (module docstring).
    (Before, a yaw friction of 0.01 N m s/rad stood in the design model to make the
    Riccati equation solvable: a mode at about 1e-5 1/s, whose solution depended on the
    solver's rounding.) The loop stays stable when the contact dissipates
    (``tests/test_full_robot.py``).
    """
    from ..full.linearize import linearize_full

    w = w or TrackGains()
    design = fp.replace(c_yaw=fp.c_yaw + w.c_design, tilt_locked=False)
    Q = np.diag([w.q_lean, w.q_swing, w.q_tilt, w.q_yaw, w.q_rate, w.q_wheel, w.q_rate,
                 w.q_tilt_rate])
    R = np.diag([w.r_drive, w.r_tilt])
    out = np.zeros((SCHED_N, SCHED_STRIDE))
    for k in range(SCHED_N):
        om = SCHED_LO + k * SCHED_STEP
        sys = linearize_full(design, {"gamma_dot": om}, inputs=("tau_d", "tau_t"))
        idx = [sys.state_labels.index(n) for n in TRACK_STATES]
        A, B = sys.A[np.ix_(idx, idx)], sys.B[idx]
        K = lqr(A, B, Q, R,
                what=f"tracking loop's LQR at gamma_dot = {om:g} rad/s").K
        rows = [3, 4, 5, 6, 7]  # accelerations of alpha, beta, gamma, theta, beta_a
        Mss = np.column_stack([A[rows][:, 0], A[rows][:, 1], A[rows][:, 2], B[rows]])
        sens = solve_min_norm(Mss, -A[rows][:, 3])  # beta_a's column is 0: no effect
        out[k, :2 * len(TRACK_STATES)] = K.ravel()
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
