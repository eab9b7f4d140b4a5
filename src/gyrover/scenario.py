"""Scenarios: every key a run accepts, validated, and the run summary.

A scenario is a flat set of keys (from a TOML file, then ``--set KEY=VALUE``
overrides). Keys, by group:

* initial state: ``x0 y0 alpha0 beta0 gamma0 alpha_dot0 beta_dot0 gamma_dot0`` (SI, rad);
  ``x0, y0`` is the contact point A;
* simulation: ``duration control_period max_step record_period beta_min seed``
  (``control_period = 0``: continuous control in an adaptive integrator);
* model: ``m R Ix Iz g`` (:class:`gyrover.Params`);
* controller gains: the fields of the controller's gain model (e.g. ``k1 k2 h3_min``);
* task keys (e.g. ``goal_x goal_y goal_tolerance``, ``line_x2 line_y2``, ``waypoints``).

Anything else is an error (:class:`ScenarioError`, a ``ValueError``).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ._hints import did_you_mean
from .control import Controller, get_controller
from .model import STATE_NAMES
from .numerics.lqr import LQRDesignError
from .params import Params
from .robot import Robot
from .tasks import GOAL_TOLERANCE, TaskSpec, get_task

__all__ = ["ScenarioError", "SimSettings", "Scenario", "FullSetup", "load_scenario", "STATE_KEYS",
           "ROBOTS", "FULL_STATE_KEYS", "FULL_EXTRA_KEYS", "INNER_LOOPS", "FULL_MAX_STEP"]

STATE_KEYS: tuple[str, ...] = tuple(f"{n}0" for n in STATE_NAMES)
PARAM_KEYS: tuple[str, ...] = ("m", "R", "Ix", "Iz", "g")


class ScenarioError(ValueError):
    """A scenario key or value is not acceptable (one-line message)."""


class SimSettings(BaseModel):
    """Simulation settings of a run."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    duration: float = Field(15.0, gt=0, allow_inf_nan=False, description="run length [s]")
    control_period: float = Field(
        1e-3, ge=0, allow_inf_nan=False, description="controller sample period [s]; 0 = continuous"
    )
    max_step: float = Field(1e-3, gt=0, allow_inf_nan=False, description="max RK4 step [s]")
    record_period: float = Field(0.01, gt=0, allow_inf_nan=False, description="trajectory rows [s]")
    beta_min: float = Field(0.3, gt=0, lt=math.pi / 2, allow_inf_nan=False,
                            description="fall when beta leaves (beta_min, pi - beta_min)")
    seed: int = Field(0, ge=0, description="random seed")


SIM_KEYS: tuple[str, ...] = tuple(SimSettings.model_fields)


@dataclass(frozen=True)
class Scenario:
    """A fully resolved, validated run description."""

    task: TaskSpec
    controller: Controller
    params: Params
    gains: BaseModel
    sim: SimSettings
    s0: np.ndarray
    ref: np.ndarray
    values: dict = field(default_factory=dict)  #: every resolved key
    notes: dict = field(default_factory=dict)  #: e.g. whether gamma_dot0 was defaulted
    robot: Robot | None = None  #: the simulated hardware (None: ideal)
    realism: object | None = None  #: gyrover.hardware.Realism when realism != ideal
    kind: str = "disk"  #: the robot (key ``robot``): "disk" or "full"
    full: FullSetup | None = None  #: the full robot's parameters and on-board loop


def _switch(key: str, v: object) -> bool:
    """A yes/no gain: true/false (TOML or text, any case) or 1/0."""
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.strip().lower() in ("true", "false"):
        return v.strip().lower() == "true"
    try:
        x = _number(key, v)
    except ScenarioError:
        raise ScenarioError(f"{key}: expected true or false (or 1/0), got {v!r}") from None
    if x not in (0.0, 1.0):
        raise ScenarioError(f"{key}: expected true or false (or 1/0), got {v!r}")
    return x == 1.0


def _number(key: str, v: object) -> float:
    if isinstance(v, bool):
        raise ScenarioError(f"{key}: expected a number, got {v!r}")
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            raise ScenarioError(f"{key}: expected a number, got {v!r}") from None
    if not isinstance(v, int | float):
        raise ScenarioError(f"{key}: expected a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise ScenarioError(f"{key}: value must be finite, got {v!r}")
    return x


def _validation_message(e: ValidationError) -> str:
    err = e.errors()[0]
    loc = ".".join(str(p) for p in err.get("loc", ()))
    msg = err.get("msg", str(e)).removeprefix("Value error, ")
    return f"{loc}: {msg}" if loc else msg


def read_toml(path: str | Path) -> dict:
    """Read a scenario file; raises :class:`ScenarioError` if unreadable or malformed."""
    p = Path(path)
    try:
        with p.open("rb") as f:
            data = tomllib.load(f)
    except OSError as e:
        raise ScenarioError(f"cannot read scenario file {str(p)!r}: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"scenario file {str(p)!r} is not valid TOML: {e}") from None
    flat: dict = {}
    for k, v in data.items():
        if isinstance(v, dict):  # allow [model] / [controller] style tables: flatten them
            flat.update(v)
        else:
            flat[k] = v
    return flat


def parse_sets(items: list[str] | None) -> dict[str, str]:
    """``["k=v", ...]`` -> dict; raises :class:`ScenarioError` for items without '='."""
    out: dict[str, str] = {}
    for it in items or []:
        if "=" not in it:
            raise ScenarioError(f"--set expects KEY=VALUE, got {it!r}")
        k, v = it.split("=", 1)
        out[k.strip()] = v.strip()
    return out


#: the robots a scenario can run on (key ``robot``)
ROBOTS: tuple[str, ...] = ("disk", "full")
#: initial-state keys of the full robot beyond the disk's (``beta_a0`` is a robot key)
FULL_STATE_KEYS: tuple[str, ...] = ("theta0", "theta_dot0", "beta_a_dot0")
#: keys of the full robot's on-board loops, with their defaults
FULL_EXTRA_KEYS: dict = {"h_comp": 0.0, "inner_loop": "model"}
#: how the disk laws drive the full robot (key ``inner_loop``)
INNER_LOOPS: tuple[str, ...] = ("model", "track", "direct")
#: the full robot's default RK4 step [s] (the gimbal's nutation is fast)
FULL_MAX_STEP = 2.5e-4


@dataclass(frozen=True)
class FullSetup:
    """What a scenario on the full robot (``robot = "full"``) adds: its parameters and
    the on-board loop that realises the law's commands (:mod:`gyrover.full.robot`)."""

    params: Any  #: gyrover.full.params.FullParams
    onboard: str  #: a key of gyrover.full.robot.ONBOARD
    h_comp: bool
    K: np.ndarray | None = None  #: standstill LQR gain (stand / lqr, nonlinear)
    schedule: np.ndarray | None = None  #: gain schedule of the balance-and-steer loop
    realism: Any = None  #: gyrover.hardware.Realism, None for ideal (exact states)
    sensors: Any = None  #: gyrover.full.robot.FullSensors (its own encoders)


def load_scenario(
    task: str,
    controller: str = "paper",
    *,
    file: str | Path | None = None,
    overrides: dict | None = None,
    extra_keys: dict | None = None,
    robot: str | None = None,
) -> Scenario:
    """Resolve a scenario: task defaults, then the file, then ``overrides``.

    ``robot`` (or the key ``robot``; the argument wins): ``"disk"`` (default, the paper's
    model) or ``"full"`` (wheel, mechanism and flywheel: the model keys are those of
    :class:`gyrover.full.params.FullParams`, ``sc.full`` holds the on-board loop and
    ``sc.params`` is the disk model the laws use, ``FullParams.disk_params()``).
    ``extra_keys`` lets a caller (e.g. the hardware layer) accept more keys with defaults.
    Raises :class:`ScenarioError` for unknown keys, non-numeric or non-finite values and
    physically impossible parameters or states.
    """
    try:
        tspec = get_task(task)
        ctrl = get_controller(task, controller)
    except (ValueError, KeyError) as e:
        raise ScenarioError(str(e).strip("'\"")) from None
    raw: dict = {}
    if file is not None:
        raw.update(read_toml(file))
    raw.update(overrides or {})
    kind = str(robot if robot is not None else raw.get("robot", "disk")).strip()
    raw.pop("robot", None)
    if kind not in ROBOTS:
        raise ScenarioError(f"robot: expected {' or '.join(ROBOTS)}, got {kind!r}")
    full = kind == "full"
    if task == "stand" and not full:
        raise ScenarioError("task stand needs --robot full (key robot = full): the disk "
                            "model has no flywheel")

    gain_keys = tuple(ctrl.gains.model_fields)
    task_keys = dict(tspec.keys)
    extra = dict(extra_keys or {})
    state_keys = STATE_KEYS + (FULL_STATE_KEYS if full else ())
    if full:
        from .full.params import FullParams

        model_keys: tuple[str, ...] = tuple(FullParams.model_fields)
        hw_keys = _full_hardware_keys()
        extra = {**FULL_EXTRA_KEYS, **extra}
    else:
        model_keys = PARAM_KEYS
        hw_keys = _hardware_keys()
    known = set(state_keys) | set(SIM_KEYS) | set(model_keys) | set(gain_keys) | set(task_keys)
    known |= set(extra) | set(hw_keys) | {"robot"}
    unknown = sorted(set(raw) - known)
    if unknown:
        hint = ""
        if full:
            hint = " for the full robot" + (" (it has per-body masses and inertias)"
                                            if unknown[0] in PARAM_KEYS else "")
        raise ScenarioError(f"unknown key {unknown[0]!r}{hint}"
                            f"{did_you_mean(unknown[0], known)}; `gyrover keys` lists every key")

    def num_or_none(k, v):
        return None if v is None else _number(k, v)

    # model parameters
    if full:
        fp = _full_params({k: raw[k] for k in model_keys if k in raw})
        params = fp.disk_params()
    else:
        pvals = {k: _number(k, raw[k]) for k in PARAM_KEYS if k in raw}
        try:
            params = Params(**pvals)
        except ValidationError as e:
            raise ScenarioError(_validation_message(e)) from None
    # simulation settings
    svals: dict = {"duration": tspec.duration}
    if full:
        svals["max_step"] = FULL_MAX_STEP
    for k in SIM_KEYS:
        if k in raw:
            x = _number(k, raw[k])
            if k == "seed":
                if x != int(x):
                    raise ScenarioError(f"seed: expected an integer, got {raw[k]!r}")
                x = int(x)
            svals[k] = x
    try:
        sim = SimSettings(**svals)
    except ValidationError as e:
        raise ScenarioError(_validation_message(e)) from None
    # gains
    try:
        gains = ctrl.gains(**{k: (_switch if ctrl.gains.model_fields[k].annotation is bool
                                  else _number)(k, raw[k]) for k in gain_keys if k in raw})
        # a design the gains compute (balance/lqr's K): no stabilising gain is bad input
        gains.model_dump()
    except ValidationError as e:
        raise ScenarioError(_validation_message(e)) from None
    except LQRDesignError as e:
        raise ScenarioError(str(e)) from None
    # task keys (strings allowed only where the default is a string)
    tvals = {}
    for k, default in task_keys.items():
        v = raw.get(k, default)
        tvals[k] = v if isinstance(default, str) or default is None and isinstance(v, str) \
            else num_or_none(k, v)
    for k, default in extra.items():
        v = raw.get(k, default)
        extra[k] = ((v.strip() if isinstance(v, str) else v) if isinstance(default, str)
                    else num_or_none(k, v))
    # initial state
    st = {k: num_or_none(k, raw.get(k, tspec.start.get(k, 0.0))) for k in state_keys}
    if not 0.0 < st["beta0"] < math.pi:
        raise ScenarioError(f"beta0 must lie in (0, pi), got {st['beta0']!r}")
    if not sim.beta_min < st["beta0"] < math.pi - sim.beta_min:
        raise ScenarioError(
            f"beta0 = {st['beta0']!r} is already fallen (beta_min = {sim.beta_min!r})"
        )
    notes: dict = {}
    if st["gamma_dot0"] is None:
        if task == "balance":
            from .control.balance import steady_turn_gamma_dot

            try:
                st["gamma_dot0"] = steady_turn_gamma_dot(params, st["beta0"], st["alpha_dot0"])
            except ValueError as e:
                raise ScenarioError(f"gamma_dot0 not given and {e}") from None
            notes["gamma_dot0"] = "steady turn (beta_ddot(0) = 0)"
        else:
            st["gamma_dot0"] = 0.0
    try:
        ref = np.asarray(tspec.make_ref(tvals), dtype=float)
    except ValueError as e:
        raise ScenarioError(str(e)) from None
    s0 = np.array([st[k] for k in STATE_KEYS], dtype=float)
    if not np.all(np.isfinite(s0)):
        bad = next(k for k, v in zip(STATE_KEYS, s0, strict=True) if not math.isfinite(v))
        how = f" ({notes[bad]})" if bad in notes else ""
        raise ScenarioError(f"initial state is not finite: {bad} = {s0[STATE_KEYS.index(bad)]!r}"
                            f"{how}")
    if sim.control_period == 0 and ctrl.extra.get("stateful", False):
        raise ScenarioError(f"controller {ctrl.name!r} for {task!r} keeps memory between "
                            "samples: control_period must be > 0")
    if full:
        realism, sensors, hw_values = _full_realism({k: raw[k] for k in hw_keys if k in raw})
        _check_trackers(realism, sensors, sim.control_period)
        setup, s0 = _full_setup(fp, ctrl, controller, gains, sim, st, s0, extra, realism,
                                sensors)
        values = {**st, **sim.model_dump(), **fp.model_dump(), **gains.model_dump(), **tvals,
                  **extra, "h_comp": float(setup.h_comp), **hw_values, "robot": "full"}
        return Scenario(tspec, ctrl, params, gains, sim, s0, ref, values, notes, None, realism,
                        "full", setup)
    robot_, realism, hw_values = _robot(ctrl.plant, {k: raw[k] for k in hw_keys if k in raw},
                                        params)
    if sim.control_period == 0 and robot_ is not None:
        raise ScenarioError("control_period = 0 (continuous control) needs realism = ideal")
    _check_trackers(realism, None, sim.control_period)
    values = {**st, **sim.model_dump(), **params.model_dump(), **gains.model_dump(), **tvals,
              **extra, **hw_values}
    return Scenario(tspec, ctrl, params, gains, sim, s0, ref, values, notes, robot_, realism)


def _check_trackers(realism, sensors, period: float) -> None:
    """The encoder trackers of the estimator must be stable at the control period."""
    from .hardware.settings import check_tracker_sampling

    if realism is None or not realism.estimator:
        return
    pairs = [("est_enc_bandwidth", realism.est_enc_bandwidth)]
    if sensors is not None:
        pairs.append(("est_joint_bandwidth", sensors.est_joint_bandwidth))
    try:
        for name, w in pairs:
            check_tracker_sampling(name, w, period)
    except ValueError as e:
        raise ScenarioError(str(e)) from None


def _full_params(given: dict):
    """:class:`gyrover.full.params.FullParams` from scenario values (``tilt_locked`` a
    switch, every other field a number)."""
    from .full.params import FullParams

    vals = {k: _switch(k, v) if k == "tilt_locked" else _number(k, v) for k, v in given.items()}
    try:
        return FullParams(**vals)
    except ValidationError as e:
        raise ScenarioError(_validation_message(e)) from None


def _full_setup(fp, ctrl: Controller, controller: str, gains: BaseModel, sim: SimSettings,
                st: dict,
                s8: np.ndarray, extra: dict, realism: Any, sensors: Any
                ) -> tuple[FullSetup, np.ndarray]:
    """The full robot's checks, initial state and on-board loop for a resolved scenario."""
    from .full.robot import S_BAD, S_TH, S_THD, initial_state

    if sim.control_period == 0:
        raise ScenarioError("control_period = 0 (continuous control) is not available for "
                            "the full robot")
    if abs(st["theta0"]) >= math.pi:
        raise ScenarioError(f"theta0 = {st['theta0']!r} must lie in (-pi, pi)")
    h_comp = extra["h_comp"]
    if h_comp not in (0.0, 1.0):
        raise ScenarioError(f"h_comp: expected 0 or 1, got {h_comp!r}")
    inner = str(extra["inner_loop"])
    if inner not in INNER_LOOPS:
        raise ScenarioError(f"inner_loop: expected {' or '.join(INNER_LOOPS)}, got {inner!r}")
    s0 = initial_state(fp, s8)
    s0[S_TH], s0[S_THD], s0[S_BAD] = st["theta0"], st["theta_dot0"], st["beta_a_dot0"]
    K = schedule = None
    if controller in ("lqr", "nonlinear"):
        from .full.control import lqr_gain

        try:
            K = lqr_gain(fp, gains)
        except ValueError as e:
            raise ScenarioError(str(e)) from None
        onboard = controller
    elif controller == "none":
        onboard = "none"
    elif inner == "direct":
        onboard = ctrl.plant  # torque (eq. 1) or velocity (eq. 18) commands, tilt realised
    else:
        from .full.control import tracking_schedule

        if fp.tilt_locked:
            raise ScenarioError(f"inner_loop = {inner} steers by the flywheel tilt: tilt_locked "
                                "must be false")
        schedule = tracking_schedule(fp)
        onboard = inner + ("-torque" if ctrl.plant == "torque" else "")
    return FullSetup(fp, onboard, bool(h_comp), K, schedule, realism, sensors), s0


def _full_hardware_keys() -> dict:
    """Realism keys of the full robot: the disk's (:func:`_hardware_keys`) and its own
    encoders' (:class:`gyrover.full.robot.FullSensors`)."""
    from .full.robot import FullSensors

    return {**_hardware_keys(), **FullSensors().model_dump()}


def _full_realism(given: dict) -> tuple:
    """(Realism or None, FullSensors, values) of the full robot from the keys given."""
    from .full.robot import NOT_FOR_FULL, FullSensors, check_full_realism
    from .hardware import Realism

    name = str(given.pop("realism", "ideal")).strip()
    na = sorted(set(given) & set(NOT_FOR_FULL))
    if na:
        raise ScenarioError(f"{na[0]}: does not apply to the full robot (its motors and "
                            "limits are the model keys drive_torque_max, tilt_torque_max, "
                            "tilt_rate_max, spin_torque_max; see docs/full-robot.md)")
    own = {k: given.pop(k) for k in list(given) if k in FullSensors.model_fields}
    try:
        sensors = FullSensors(**{k: _number(k, v) for k, v in own.items()})
    except ValidationError as e:
        raise ScenarioError(_validation_message(e)) from None
    if name == "ideal" and not given:
        realism = None
        if own:
            raise ScenarioError(f"{next(iter(own))}: the full robot's encoders need a realism "
                                "(e.g. realism = paper, or enc = true)")
    else:
        try:
            realism = Realism.from_values(name, given)
            check_full_realism(realism)
        except ValidationError as e:
            raise ScenarioError(_validation_message(e)) from None
        except (ValueError, TypeError) as e:
            raise ScenarioError(str(e)) from None
    vals = {"realism": name}
    if realism is not None:
        vals.update({k: v for k, v in realism.model_dump().items() if k not in NOT_FOR_FULL})
        vals.update(sensors.model_dump())
    return realism, sensors, vals


def _hardware_keys() -> dict:
    """Realism keys (``realism`` and one per hardware piece) with their defaults."""
    from .hardware import realism_keys

    return {"realism": "ideal", **realism_keys()}


def _robot(kind: str, given: dict, params: Params) -> tuple:
    """Build the simulated robot from the realism keys that were given."""
    name = str(given.pop("realism", "ideal")).strip()
    if name == "ideal" and not given:
        return None, None, {"realism": "ideal"}
    from .hardware import Realism, build_robot

    try:
        realism = Realism.from_values(name, given)
    except ValidationError as e:
        raise ScenarioError(_validation_message(e)) from None
    except (ValueError, TypeError) as e:
        raise ScenarioError(str(e)) from None
    return build_robot(kind, realism, params), realism, {"realism": name, **realism.model_dump()}


def engine_kwargs(sc: Scenario, duration: float | None = None) -> dict[str, Any]:
    """The one mapping from a resolved scenario to the engine's keyword arguments.

    What :func:`gyrover.sim.simulate_batch` takes (and :func:`gyrover.sim.simulate`, with
    ``plant_params`` as a :class:`~gyrover.Params` and ``gains`` as the gain model):
    the true plant parameters, the gain vector, the task reference, run length, control
    period, integration step, fall threshold, the goal distance kernel and tolerance, and
    the simulated robot when realism is not ideal.
    """
    if sc.kind != "disk":
        raise ScenarioError(f"this runs the disk model only (robot = disk); a robot = {sc.kind} "
                            "scenario runs with gyrover run --robot full")
    s = sc.sim
    tol = sc.values.get("goal_tolerance")
    robot = getattr(sc, "robot", None)
    extra = {} if robot is None else {"robot": robot, "hw_params": robot.hp}
    return dict(**extra,
        plant_params=sc.params.as_array(), gains=sc.controller.gain_vector(sc.gains),
        ref=sc.ref, duration=float(duration if duration is not None else s.duration),
        control_period=s.control_period, max_step=s.max_step, beta_min=s.beta_min,
        distance=sc.task.distance,
        goal_tolerance=float(tol) if tol is not None else GOAL_TOLERANCE,
    )
