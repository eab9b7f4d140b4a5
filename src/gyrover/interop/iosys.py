"""The Gyrover plant (and its stateless control laws) as python-control I/O systems.

Specification
-------------
:func:`iosys` returns a ``control.NonlinearIOSystem`` whose update function is the
simulator's own state derivative (:func:`gyrover.model.torque_model`, eq. 1 with the
contact kinematics eq. 17; or :func:`gyrover.model.velocity_model`, eq. 18), so
``control.input_output_response`` integrates exactly what ``gyrover.sim`` integrates.

* torque plant: 8 states :data:`gyrover.model.STATE_NAMES`
  ``x, y, alpha, beta, gamma, alpha_dot, beta_dot, gamma_dot`` (SI, rad); inputs
  ``u1, u2`` [N m]; outputs: the states.
* velocity plant: 6 states ``x, y, alpha, beta, gamma, beta_dot``; inputs
  ``u_alpha, u_gamma`` [rad/s], tracked exactly (eq. 18); outputs: the 8 states of
  STATE_NAMES, ``alpha_dot = u_alpha`` and ``gamma_dot = u_gamma`` (direct feedthrough).

:func:`controller_iosys` wraps a registered gyrover control law with no memory between
samples (e.g. Prop. 1) as a static system from the 8 state outputs to the plant inputs,
for closed loops built with ``control.interconnect``.
"""

from __future__ import annotations

import numpy as np

from ..control.base import Controller
from ..model import STATE_NAMES, torque_model, velocity_model
from ..params import Params

__all__ = ["iosys", "controller_iosys", "closed_loop"]

VELOCITY_STATES: tuple[str, ...] = ("x", "y", "alpha", "beta", "gamma", "beta_dot")
_VEL_IDX = [STATE_NAMES.index(n) for n in VELOCITY_STATES]


def iosys(robot: str = "disk", *, plant: str = "torque", params: Params | None = None,
          name: str | None = None):
    """The nonlinear plant as a ``control.NonlinearIOSystem`` (module docstring).

    Parameters
    ----------
    robot : {"disk"}
        The rolling disk (the full robot's system is not wired yet: NotImplementedError).
    plant : {"torque", "velocity"}
        Eq. (1) with torques (u1, u2) or eq. (18) with rate commands (u_alpha, u_gamma).
    params : Params, optional
        Physical parameters m, R, I_x, I_z, g (default :class:`Params`).
    name : str, optional
        System name (default ``"gyrover_<plant>"``).
    """
    import control

    if robot == "full":
        raise NotImplementedError("iosys(robot='full') needs the full robot's model "
                                  "(gyrover.full), which is not wired into gyrover.iosys")
    if robot != "disk":
        raise ValueError(f"unknown robot {robot!r} (disk)")
    p = params or Params()
    pa = p.as_array()
    if plant == "torque":
        def upd(t, x, u, prm):
            return torque_model(pa, x, u)

        def out(t, x, u, prm):
            return np.asarray(x, dtype=float)

        return control.nlsys(upd, out, states=list(STATE_NAMES), inputs=["u1", "u2"],
                             outputs=list(STATE_NAMES), name=name or "gyrover_torque")
    if plant == "velocity":
        def full(x, u):
            s = np.empty(8)
            s[_VEL_IDX] = x
            s[5], s[7] = u[0], u[1]
            return s

        def upd_v(t, x, u, prm):
            return velocity_model(pa, full(x, u), u)[_VEL_IDX]

        def out_v(t, x, u, prm):
            return full(x, u)

        return control.nlsys(upd_v, out_v, states=list(VELOCITY_STATES),
                             inputs=["u_alpha", "u_gamma"], outputs=list(STATE_NAMES),
                             name=name or "gyrover_velocity")
    raise ValueError(f"unknown plant {plant!r} (torque or velocity)")


def controller_iosys(controller: Controller, s0: np.ndarray, *, params: Params | None = None,
                     gains=None, ref: np.ndarray | None = None, name: str | None = None):
    """A memoryless gyrover law as a static ``control.NonlinearIOSystem``.

    The law's memory is initialised once from the initial state ``s0`` (8,) (Prop. 1 keeps
    the sign of alpha_dot(0) there) and never changes; laws that update their memory at
    each sample (``extra["stateful"]``) are refused with ValueError.
    """
    import control

    if controller.extra.get("stateful", False):
        raise ValueError(f"controller {controller.name!r} keeps memory between samples: "
                         "it is not a static system")
    pc = (params or Params()).as_array()
    g = controller.gain_vector(gains)
    rf = np.zeros(1) if ref is None else np.atleast_1d(np.asarray(ref, dtype=float))
    cs = np.zeros(controller.n_memory)
    controller.init(np.asarray(s0, dtype=float), pc, g, rf, cs)
    ins = ["u1", "u2"] if controller.plant == "torque" else ["u_alpha", "u_gamma"]

    def out(t, x, u, prm):
        y = np.zeros(2)
        controller.law(t, np.asarray(u, dtype=float), pc, g, rf, cs.copy(), y)
        return y

    return control.nlsys(None, out, inputs=list(STATE_NAMES), outputs=ins,
                         name=name or f"{controller.task}_{controller.name}")


def closed_loop(controller: Controller, s0: np.ndarray, *, params: Params | None = None,
                gains=None, ref: np.ndarray | None = None):
    """Plant :func:`iosys` in feedback with :func:`controller_iosys` (continuous control).

    Outputs: the 8 states and the two plant inputs; no external input.
    """
    import control

    p = params or Params()
    plant = iosys(plant=controller.plant, params=p)
    law = controller_iosys(controller, s0, params=p, gains=gains, ref=ref)
    ins = law.output_labels
    return control.interconnect([plant, law], inputs=[], outputs=list(STATE_NAMES) + ins,
                                name="gyrover_closed_loop")
