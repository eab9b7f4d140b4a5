"""The closed loop, written once: stage kernels and the rollout that sequences them.

One control period of one run (or of a batch, component-first: see
:mod:`gyrover.engine.ops`)::

    controller step   observe (sensors, estimator) -> sh; at k = 0 init; law -> u
    plant step        hold (the robot's on_sample latch of u); then advance:
                      n_sub RK4 sub-steps of deriv under the held u, disturbances
                      (pushes) in [t, t + Tc), and the end check (fall / non-finite)
    monitors          max |beta - pi/2|, smallest goal distance, first time within tol;
                      the robot's outputs (if it declares any) and their extremes
    robot check       the robot's own ends (if it declares any): lift-off, slip, ...

:func:`bind` returns these kernels for one (controller, robot, goal distance) triple, as
closures over the bound kernels; numba compiles a closure's free variables as constants,
so the compiled drivers inline the law and the robot as if they were written in place.
Every driver calls them: the numpy driver (:mod:`gyrover.engine.numpy_driver`) runs
:attr:`Loop.rollout` once over the whole batch, the compiled per-run driver
(:mod:`gyrover.engine.compiled`) once per run, and external sources of actions (a
Gymnasium vector environment) call :attr:`Loop.plant_step` through
:mod:`gyrover.engine.step`; loops whose parts live apart (the live system's sensor server
and controller process) call the stages one by one through :mod:`gyrover.engine.stages`
(:func:`bind_plant` and :func:`bind_control`, the law side of the controller step).

Semantics of :attr:`Loop.rollout` (the reference for every driver): at sample ``k``
(``t = k Tc``) the controller step and the hold act on a copy of the state; a run that
has ended keeps its state, memory and command. Monitors see the state after the hold.
A robot that declares end reasons may end a run at a sample (after the hold and the
monitors: its ``check`` sees the state, the held command and its outputs), with reason
code ``R_ROBOT + k``, before that sample is recorded; then, with ``stop``, a run ends at
its first sample within ``tol`` of the goal (reason ``goal``), likewise. A run whose
state after a control period is not finite ends with reason ``non_finite``; one whose
lean left ``(beta_min, pi - beta_min)`` with ``fell``; both keep their last valid state.
The trajectory gets a row every ``rec_every`` samples while the run is active, and one
final row at its end; each row holds ``t``, the 8 model states, the held command and the
robot's outputs of that state and command (their extremes are taken over the same
samples and the final state).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._jit import kernel, where
from ..model import SB, SX
from .ops import any_k, commit_k, copy_k, extremes_k, full_k, held_k, record_k, record_out_k
from .rk4 import RK4, Tableau, make_step
from .spec import R_DURATION, R_FELL, R_GOAL, R_NON_FINITE, R_ROBOT

__all__ = ["Loop", "Plant", "bind", "bind_run", "bind_plant", "bind_control", "end_status_k",
           "end_code_k"]


@kernel
def end_code_k(finite, beta, beta_min):
    """End code after a control period: ``R_DURATION`` (0: still running), ``R_FELL``
    (beta out of ``(beta_min, pi - beta_min)``) or ``R_NON_FINITE`` (``finite`` false:
    some state component overflowed or is NaN; checked first)."""
    up = (beta > beta_min) & (beta < np.pi - beta_min)
    return where(finite, where(up, R_DURATION, R_FELL), R_NON_FINITE)


@kernel
def end_status_k(s, beta_min):
    """:func:`end_code_k` of the full state ``s``."""
    fin = np.isfinite(s[SX])
    for j in range(SX + 1, s.shape[0]):
        fin = fin & np.isfinite(s[j])
    return end_code_k(fin, s[SB], beta_min)


@kernel
def _no_distance(s, ref):  # never called: HAS_DIST is False
    return 0.0 * s[SX]  # a zero shaped like one state component


@kernel
def _no_outputs(pp, hp, s, u, ds, out):  # never called: n_out is 0
    return


@kernel
def _no_check(t, s, u, hp, out):  # never called: the robot has no end reasons
    return 0


@dataclass(frozen=True)
class Loop:
    """The stage kernels of one (controller, robot, distance) triple; see the module
    docstring. Every attribute is a kernel (numpy over a batch, or compiled per run).

    Attributes
    ----------
    controller_step : ``(t, k, s, pc, hp, g, ref, seed, cs, em, sh, u)``
        Observe (writes ``sh``, ``em``), init at ``k = 0`` (``cs``), law (``u``).
    hold : ``(t, s, u, hp)``
        The robot's latch of a new command (``on_sample``).
    advance : ``(t, s, u, pp, hp, n_sub, h, Tc, beta_min, K, tmp) -> status``
        RK4 sub-steps, disturbances and :func:`end_status_k`, in place on ``s``.
    plant_step : ``(t, s, u, pp, hp, n_sub, h, Tc, beta_min, K, tmp) -> status``
        ``hold`` then ``advance``: one control period under a given command.
    monitor : ``(s, ref, t, tol, maxlean, dmin, tgoal) -> (maxlean, dmin, tgoal)``
    signals : ``(pp, hp, s, u, ds, out, omin, omax)``
        The robot's outputs into ``out``, folded into their extremes.
    check : ``(t, s, u, hp, out) -> code``
        The robot's end check (0: go on; else ``k``, 1-based, of its end reasons).
    rollout : see :func:`bind`.
    sample : ``(t, k, s, pp, pc, hp, g, ref, seed, cs, em, sh, u, s2, cs2, em2, u2, tmp,
        out, omin, omax, tol, stop, active, reason, t_end, maxlean, dmin, tgoal)
        -> (active, reason, t_end, maxlean, dmin, tgoal)``
        A sample up to its record: controller step and hold (committed for the active
        runs), monitors, the robot's outputs and end check, the goal stop.
    record : ``(traj, nrec, run, active, t, s, u, out) -> nrec``
        A trajectory row for the active runs.
    period : ``(t, s, u, pp, hp, sn, K, tmp, n_sub, h, Tc, beta_min, active, reason,
        t_end) -> (active, reason, t_end)``
        The control period: ``advance`` on a copy, committed while the run goes on.
    finish : ``(s, pp, hp, u, ref, tmp, out, omin, omax, tol, t_end, maxlean, dmin,
        tgoal) -> (maxlean, dmin, tgoal)``
        The monitors and outputs of the final state.

    observe : ``(t, k, s, hp, seed, em, sh)``
        The robot's sensors and estimator (the first half of ``controller_step``).
    control : ``(t, first, sh, pc, g, ref, cs, u)``
        The law side of ``controller_step`` (:func:`bind_control`).
    sample_copy, sample_commit, sample_end, period_end
        The parts of ``sample`` (``sample_copy``; ``controller_step`` = ``observe``,
        ``control``; ``hold``; ``sample_commit``; ``sample_end``) and of ``period``
        (``copy_k``; ``n_sub`` times ``rk_step`` under the held command; ``period_end``:
        disturbances, end check, commit), in that order.

    ``rollout`` is ``sample``, ``record``, ``period`` per sample and ``finish`` at the end;
    the lane driver (:mod:`gyrover.engine.lanes`) calls the same parts, in the same order
    for each run, over a block of runs, one lane loop per part (each then an innermost
    loop that LLVM can vectorise).
    """

    controller_step: Callable
    hold: Callable
    advance: Callable
    plant_step: Callable
    monitor: Callable
    rollout: Callable
    rk_step: Callable
    stages: int
    signals: Callable
    check: Callable
    sample: Callable
    record: Callable
    period: Callable
    finish: Callable
    observe: Callable
    control: Callable
    sample_copy: Callable
    sample_commit: Callable
    sample_end: Callable
    period_end: Callable


@dataclass(frozen=True)
class Plant:
    """The plant-side kernels of one robot (see :class:`Loop`): ``hold``, ``advance``,
    ``plant_step``, the RK step and its number of stages, and ``advance_end``
    ``(t, s, hp, Tc, beta_min) -> status``: what ``advance`` does after its RK
    sub-steps (disturbances in ``[t, t + Tc)``, :func:`end_status_k`)."""

    hold: Callable
    advance: Callable
    plant_step: Callable
    rk_step: Callable
    stages: int
    advance_end: Callable


def unique_names(kernels: tuple, *closures: Callable) -> None:
    """Suffix each closure's ``__qualname__`` with a hash of the kernels it binds.

    numba names compiled code by qualname and a per-process counter. Two engines built
    from the same closure source but different kernels, compiled in two processes and both
    loaded from the on-disk cache into a third, could then carry the same symbol names,
    and the linker would resolve one engine's calls to the other's code. Names of their
    own avoid that (compilation is lazy, so renaming before the first call is enough).
    """
    refs = " ".join(f"{getattr(k, '__module__', '')}:{getattr(k, '__qualname__', repr(k))}"
                    for k in kernels)
    suffix = hashlib.sha256(refs.encode()).hexdigest()[:12]
    for f in closures:
        fn = getattr(f, "py_func", f)
        fn.__qualname__ = f"{fn.__qualname__}_{suffix}"


def bind_plant(deriv: Callable, on_sample: Callable, disturb: Callable,
               tableau: Tableau = RK4) -> Plant:
    """The plant step of a robot: hold, RK sub-steps, disturbances, end check."""
    rk_step = make_step(deriv, tableau)

    @kernel
    def hold(t, s, u, hp):
        on_sample(t, s, u, hp)

    @kernel
    def advance_end(t, s, hp, Tc, beta_min):
        disturb(t, t + Tc, s, hp)
        return end_status_k(s, beta_min)

    @kernel
    def advance(t, s, u, pp, hp, n_sub, h, Tc, beta_min, K, tmp):
        for _ in range(n_sub):
            rk_step(pp, hp, s, u, h, K, tmp)
        return advance_end(t, s, hp, Tc, beta_min)

    @kernel
    def plant_step(t, s, u, pp, hp, n_sub, h, Tc, beta_min, K, tmp):
        hold(t, s, u, hp)
        return advance(t, s, u, pp, hp, n_sub, h, Tc, beta_min, K, tmp)

    unique_names((deriv, on_sample, disturb, repr(tableau)), hold, advance_end, advance,
                 plant_step, rk_step)
    return Plant(hold, advance, plant_step, rk_step, tableau.stages, advance_end)


def bind_control(law: Callable, init: Callable) -> Callable:
    """The law side of the controller step: ``control(t, first, sh, pc, g, ref, cs, u)``
    runs ``init`` (the law's memory ``cs`` from the estimate ``sh``) when ``first``, then
    the law (writes ``u``, updates ``cs``). :attr:`Loop.controller_step` calls it after
    ``observe`` with ``first = (k == 0)``; a live controller process, whose estimate comes
    from another process, calls it alone (``first`` at a law's start or a takeover)."""

    @kernel
    def control(t, first, sh, pc, g, ref, cs, u):
        if first:
            init(sh, pc, g, ref, cs)
        law(t, sh, pc, g, ref, cs, u)

    unique_names((law, init), control)
    return control


def bind(law: Callable, init: Callable, deriv: Callable, on_sample: Callable,
         observe: Callable, disturb: Callable, distance: Callable | None = None,
         tableau: Tableau = RK4, *, outputs: Callable | None = None, n_out: int = 0,
         check: Callable | None = None) -> Loop:
    """The loop's kernels for these controller and robot kernels.

    ``rollout(run, s, pp, pc, hp, g, ref, seed, cs, em, sh, u, s2, cs2, em2, u2, sn, K,
    tmp, out, omin, omax, n_ctrl, n_sub, h, Tc, beta_min, tol, stop, rec_every, traj)``
    runs a whole rollout from the state ``s`` (updated in place, as ``cs``, ``em``,
    ``u``; ``s2 ... tmp`` are workspaces of the same shapes, ``K`` of ``(stages,) +
    s.shape``; a one-run driver may pass ``s, cs, em, u`` themselves as ``s2, cs2, em2,
    u2``, since a run that has ended leaves the loop), writes trajectory rows into
    ``traj[row, run]`` (columns 11 .. for the robot's ``n_out`` outputs, written by
    ``outputs`` into the workspace ``out``; their extremes into ``omin``, ``omax``,
    which start at +inf and -inf) and returns ``(maxlean, dmin, tgoal, reason, t_end,
    nrec)`` (scalars for one run, arrays over a batch). ``check``: the robot's end check
    (:attr:`gyrover.robot.Robot.check`), None when it declares no end reasons.
    """
    has_dist = distance is not None
    dist = distance if has_dist else _no_distance
    has_out = n_out > 0
    robot_outputs = outputs if has_out else _no_outputs
    has_check = check is not None
    robot_check = check if has_check else _no_check
    plant = bind_plant(deriv, on_sample, disturb, tableau)
    hold, rk_step, advance_end = plant.hold, plant.rk_step, plant.advance_end
    control = bind_control(law, init)

    @kernel
    def controller_step(t, k, s, pc, hp, g, ref, seed, cs, em, sh, u):
        observe(t, k, s, hp, seed, em, sh)
        control(t, k == 0, sh, pc, g, ref, cs, u)

    @kernel
    def monitor(s, ref, t, tol, maxlean, dmin, tgoal):
        lean = np.abs(s[SB] - 0.5 * np.pi)
        maxlean = where(lean > maxlean, lean, maxlean)
        if has_dist:
            d = dist(s, ref)
            dmin = where(d < dmin, d, where(np.isnan(dmin), d, dmin))
            tgoal = where(np.isnan(tgoal) & (d <= tol), t, tgoal)
        return maxlean, dmin, tgoal

    @kernel
    def signals(pp, hp, s, u, ds, out, omin, omax):
        robot_outputs(pp, hp, s, u, ds, out)
        extremes_k(out, omin, omax, n_out)

    @kernel
    def sample_copy(s, cs, em, u, s2, cs2, em2, u2):
        # the controller step and the hold act on copies (committed for active runs)
        copy_k(s2, s)
        copy_k(cs2, cs)
        copy_k(em2, em)
        copy_k(u2, u)

    @kernel
    def sample_commit(active, s, cs, em, u, s2, cs2, em2, u2):
        commit_k(active, s, s2)
        commit_k(active, cs, cs2)
        commit_k(active, em, em2)
        commit_k(active, u, u2)

    @kernel
    def sample_end(t, s, pp, hp, ref, u, tmp, out, omin, omax, tol, stop, active, reason,
                   t_end, maxlean, dmin, tgoal):
        # after the commit: monitors, the robot's outputs and end check, the goal stop
        maxlean, dmin, tgoal = monitor(s, ref, t, tol, maxlean, dmin, tgoal)
        if has_out:
            signals(pp, hp, s, u, tmp, out, omin, omax)
        if has_check:
            code = robot_check(t, s, u, hp, out)
            hit = active & (code != 0)
            reason = where(hit, R_ROBOT + code, reason)
            t_end = where(hit, t, t_end)
            active = active & np.logical_not(hit)
        if stop:
            at_goal = active & np.logical_not(np.isnan(tgoal))
            reason = where(at_goal, R_GOAL, reason)
            t_end = where(at_goal, t, t_end)
            active = active & np.logical_not(at_goal)
        return active, reason, t_end, maxlean, dmin, tgoal

    @kernel
    def sample(t, k, s, pp, pc, hp, g, ref, seed, cs, em, sh, u, s2, cs2, em2, u2, tmp, out,
               omin, omax, tol, stop, active, reason, t_end, maxlean, dmin, tgoal):
        # the sample at t = k Tc up to the record: controller step and hold (on copies,
        # committed for active runs), monitors, the robot's outputs and end check, the
        # goal stop (the lane driver calls these parts one lane loop each)
        sample_copy(s, cs, em, u, s2, cs2, em2, u2)
        controller_step(t, k, s2, pc, hp, g, ref, seed, cs2, em2, sh, u2)
        hold(t, s2, u2, hp)
        sample_commit(active, s, cs, em, u, s2, cs2, em2, u2)
        return sample_end(t, s, pp, hp, ref, u, tmp, out, omin, omax, tol, stop, active,
                          reason, t_end, maxlean, dmin, tgoal)

    @kernel
    def record(traj, nrec, run, active, t, s, u, out):
        # a trajectory row for the active runs (the robot's outputs, then the rest)
        if has_out:
            record_out_k(traj, nrec, run, active, out, n_out)
        return record_k(traj, nrec, run, active, t, s, u)

    @kernel
    def period_end(t, s, sn, hp, Tc, beta_min, active, reason, t_end):
        # after the RK sub-steps of a copy sn of s: the end of advance, then the commit
        status = advance_end(t, sn, hp, Tc, beta_min)
        ended = active & (status != R_DURATION)
        reason = where(ended, status, reason)
        t_end = where(ended, t + Tc, t_end)
        active = active & (status == R_DURATION)
        commit_k(active, s, sn)
        return active, reason, t_end

    @kernel
    def period(t, s, u, pp, hp, sn, K, tmp, n_sub, h, Tc, beta_min, active, reason, t_end):
        # the control period from t: advance a copy (the operations of `advance`), commit
        # it if the run goes on (the lane driver calls the copy, the sub-steps and
        # period_end one lane loop each)
        copy_k(sn, s)
        uh = held_k(u)
        for _ in range(n_sub):
            rk_step(pp, hp, sn, uh, h, K, tmp)
        return period_end(t, s, sn, hp, Tc, beta_min, active, reason, t_end)

    @kernel
    def finish(s, pp, hp, u, ref, tmp, out, omin, omax, tol, t_end, maxlean, dmin, tgoal):
        # after the last period: the monitors and the outputs of the final state
        maxlean, dmin, tgoal = monitor(s, ref, t_end, tol, maxlean, dmin, tgoal)
        if has_out:
            signals(pp, hp, s, u, tmp, out, omin, omax)
        return maxlean, dmin, tgoal

    @kernel
    def rollout(run, s, pp, pc, hp, g, ref, seed, cs, em, sh, u, s2, cs2, em2, u2, sn, K,
                tmp, out, omin, omax, n_ctrl, n_sub, h, Tc, beta_min, tol, stop, rec_every,
                traj):
        row = s[SX]  # one state component: a scalar (numba) or a row of runs (numpy)
        active = full_k(row, True)
        reason = full_k(row, R_DURATION)
        t_end = full_k(row, n_ctrl * Tc)
        maxlean = full_k(row, 0.0)
        dmin = full_k(row, np.nan)
        tgoal = full_k(row, np.nan)
        nrec = full_k(row, 0)
        for k in range(n_ctrl):
            t = k * Tc
            active, reason, t_end, maxlean, dmin, tgoal = sample(
                t, k, s, pp, pc, hp, g, ref, seed, cs, em, sh, u, s2, cs2, em2, u2, tmp,
                out, omin, omax, tol, stop, active, reason, t_end, maxlean, dmin, tgoal)
            if not any_k(active):
                break
            if rec_every > 0 and k % rec_every == 0:
                nrec = record(traj, nrec, run, active, t, s, u, out)
            active, reason, t_end = period(t, s, u, pp, hp, sn, K, tmp, n_sub, h, Tc,
                                           beta_min, active, reason, t_end)
            if not any_k(active):
                break
        maxlean, dmin, tgoal = finish(s, pp, hp, u, ref, tmp, out, omin, omax, tol, t_end,
                                      maxlean, dmin, tgoal)
        if rec_every > 0:
            nrec = record(traj, nrec, run, full_k(row, True), t_end, s, u, out)
        return maxlean, dmin, tgoal, reason, t_end, nrec

    unique_names((law, init, deriv, on_sample, observe, disturb, distance, repr(tableau),
                  outputs, n_out, check), controller_step, monitor, signals, sample, record,
                 period, finish, rollout, sample_copy, sample_commit, sample_end, period_end)
    return Loop(controller_step, hold, plant.advance, plant.plant_step, monitor, rollout,
                plant.rk_step, plant.stages, signals, robot_check, sample, record, period,
                finish, observe, control, sample_copy, sample_commit, sample_end, period_end)


def bind_run(controller, robot, distance: Callable | None = None) -> Loop:
    """:func:`bind` for a :class:`gyrover.control.base.Controller` and a
    :class:`gyrover.robot.Robot` (with the robot's outputs and end check, if it declares
    any): what the drivers call."""
    return bind(controller.law, controller.init, robot.deriv, robot.on_sample,
                robot.observe, robot.disturb, distance, outputs=robot.outputs,
                n_out=len(robot.output_names),
                check=robot.check if robot.end_reasons else None)
