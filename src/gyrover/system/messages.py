"""The one schema module of the live system: every message on the bus, typed and versioned.

Every message is a :class:`msgspec.Struct` tagged with its type name (field ``type``) and
carries the schema version ``v`` (:data:`SCHEMA_VERSION`), a per-sender sequence number
``seq``, the sender's ``CLOCK_MONOTONIC`` time ``mono_ns`` and the simulation time ``t``
[s]. On the bus they travel as MessagePack (floats bit-exact); the flight recorder writes
them as JSON with the JSON Schema of :func:`json_schema`. Topics, rates, fields and units:
``docs/protocol.md``.

Names, not positions: a state is written field by field (``x, y, alpha, beta, gamma,
alpha_dot, beta_dot, gamma_dot``; the paper's symbols, SI units, radians).
"""

from __future__ import annotations

import time
from typing import Any, Literal

import msgspec

__all__ = [
    "SCHEMA_VERSION", "TOPICS", "Topic", "SensorFrame", "ActuatorCommand", "Truth", "CameraFix",
    "Mode", "Joystick", "Heartbeat", "ParamsGet", "ParamsSet", "ParamsDescribe", "Supervisor",
    "Reply", "Fault", "EStop", "Event", "Status", "Ready", "encode", "decode", "decode_supervisor",
    "json_schema", "now_ns", "STATE_FIELDS", "MODES", "MessageError", "Telemetry", "TELEMETRY_HZ",
]

SCHEMA_VERSION = 1
#: rate of the ``telemetry`` topic and of the operator station's telemetry [Hz]
TELEMETRY_HZ = 50.0
#: the mechanical state, in the order of :data:`gyrover.model.STATE_NAMES`
STATE_FIELDS: tuple[str, ...] = (
    "x", "y", "alpha", "beta", "gamma", "alpha_dot", "beta_dot", "gamma_dot")
MODES: tuple[str, ...] = ("idle", "manual", "balance", "position", "line", "route", "safe_stop")


class MessageError(ValueError):
    """A message that cannot be decoded or does not match the schema (one line)."""


def now_ns() -> int:
    """CLOCK_MONOTONIC in ns (the time base every process shares on one machine)."""
    return time.monotonic_ns()


class _Msg(msgspec.Struct, tag_field="type", forbid_unknown_fields=True, kw_only=True):
    v: int = SCHEMA_VERSION
    seq: int = 0  #: per-sender sequence number (gaps are counted by receivers)
    mono_ns: int = 0  #: sender's CLOCK_MONOTONIC at send [ns]
    t: float = 0.0  #: simulation time [s]


class SensorFrame(_Msg, tag="sensor_frame", kw_only=True):
    """Sensor server -> controller, one per control period: the estimate and raw readings."""

    k: int  #: control sample index
    x: float
    y: float
    alpha: float
    beta: float
    gamma: float
    alpha_dot: float
    beta_dot: float
    gamma_dot: float
    gyro_yaw: float = 0.0  #: held raw readings [rad/s], [rad]
    gyro_roll: float = 0.0
    gyro_pitch: float = 0.0
    tilt: float = 0.0
    dropout: bool = False  #: sensors dropped out: the estimate is held
    camera_ok: bool = True  #: camera fixes arriving (False: dead reckoning)
    safety: bool = False  #: the sensor server's safety law is driving
    down: bool = False  #: the robot lies on its side (fallen or safe-stopped)
    estop: bool = False  #: the e-stop is latched: the sensor server lays the robot down


class ActuatorCommand(_Msg, tag="actuator_command", kw_only=True):
    """Controller -> sensor server: the law's output for frame ``k``."""

    k: int  #: the sensor frame this answers
    kind: Literal["torque", "velocity", "off"]  #: eq. (1) torques, eq. (18) rates, motors off
    u1: float  #: torque kind: steering torque [N m]; velocity kind: alpha_dot command [rad/s]
    u2: float  #: torque kind: drive torque [N m]; velocity kind: gamma_dot command [rad/s]
    mode: str = "balance"
    frame_mono_ns: int = 0  #: mono_ns of the frame it answers (sensor-to-command latency)


class Truth(_Msg, tag="truth", kw_only=True):
    """Sensor server (simulated robot only): true state after the sample hold, applied input."""

    k: int
    x: float
    y: float
    alpha: float
    beta: float
    gamma: float
    alpha_dot: float
    beta_dot: float
    gamma_dot: float
    u1: float  #: applied input (after limits and compensation)
    u2: float
    kind: str = "torque"
    safety: bool = False
    fallen: bool = False


class CameraFix(_Msg, tag="camera_fix", kw_only=True):
    """Tripod camera -> communication server -> robot: one pixel-quantised position fix."""

    frame: int
    exposure_t: float  #: simulation time of the exposure [s]
    exposure_mono_ns: int  #: CLOCK_MONOTONIC of the exposure [ns]
    x: float  #: ground position of the wheel centre's projection (pixel centre) [m]
    y: float
    in_view: bool


# ---------------------------------------------------------------- supervising commands
class _Cmd(_Msg, kw_only=True):
    id: str = ""  #: request id, echoed in the Reply


class Mode(_Cmd, tag="mode", kw_only=True):
    """Change mode. position: ``goal`` [x, y]; line: ``line`` [x1, y1, x2, y2]; route:
    ``waypoints`` [[x, y], ...]; ``controller``: the law's name (default: improved)."""

    mode: str
    controller: str | None = None
    goal: list[float] | None = None
    line: list[float] | None = None
    waypoints: list[list[float]] | None = None


class Joystick(_Cmd, tag="joystick", kw_only=True):
    """Manual drive: speed [m/s] (first stick) and turning rate [rad/s] (second stick)."""

    speed: float
    turn_rate: float
    deadman: bool = True  #: the operator holds the stick (False: let go -> balance)


class Heartbeat(_Cmd, tag="heartbeat", kw_only=True):
    """Operator station -> robot, for the clock-offset estimate (the manual link watchdog
    is fed by :class:`Joystick` commands only: every tab sends heartbeats)."""

    station_ns: int = 0  #: the station's clock at send [ns]


class ParamsGet(_Cmd, tag="params_get", kw_only=True):
    """Read every gain and key of the running law (reply data: name -> value)."""


class ParamsDescribe(_Cmd, tag="params_describe", kw_only=True):
    """Describe every gain (reply data: name -> {default, description, bounds})."""


class ParamsSet(_Cmd, tag="params_set", kw_only=True):
    """Set gains; validated (pydantic), applied at the next period boundary, logged."""

    values: dict[str, float]


class Fault(_Cmd, tag="fault", kw_only=True):
    """Fault injection (tests; only with ``allow_faults``): sensors drop out for a while."""

    name: Literal["sensor_dropout"]
    duration: float  #: [s] of simulation time


class EStop(_Cmd, tag="estop", kw_only=True):
    """Emergency stop (any authenticated client, a watcher too; never rate limited): goes
    from the communication server straight to the sensor server (topic ``safety/estop``),
    not through the controller, and is latched there until the driver sends
    ``reset: true``. What it does: docs/system.md, "E-stop"."""

    reset: bool = False


Supervisor = Mode | Joystick | Heartbeat | ParamsGet | ParamsDescribe | ParamsSet


class Reply(_Msg, tag="reply", kw_only=True):
    """Answer to a supervising command."""

    id: str
    ok: bool
    error: str = ""
    data: dict[str, Any] = {}


class Event(_Msg, tag="event", kw_only=True):
    """Something happened: mode change, fault, rejected command, restart, end of run."""

    source: str
    kind: str
    detail: dict[str, Any] = {}


class Status(_Msg, tag="status", kw_only=True):
    """Controller -> everyone, about 10 Hz: mode, law, counters."""

    mode: str
    task: str
    controller: str
    k: int = 0
    counters: dict[str, int] = {}
    goal: list[float] | None = None
    line: list[float] | None = None
    waypoints: list[list[float]] | None = None
    circle_radius: float | None = None


class Telemetry(_Msg, tag="telemetry", kw_only=True):
    """Sensor server -> communication server, at :data:`TELEMETRY_HZ`: the latest sensor
    frame, true state and actuator command, so that the process facing the operator
    subscribes to no per-period stream (each one costs a receiving process about a tenth of
    a core at 1 kHz in zenoh's receive path, measured: docs/system.md)."""

    k: int  #: the period of the frame and the truth
    frame: SensorFrame
    truth: Truth | None = None  #: None on hardware that does not know its true state
    command: ActuatorCommand | None = None  #: the last command received (None before one)


class Ready(_Msg, tag="ready", kw_only=True):
    """A program announces that its subscriptions are declared (lockstep start)."""

    name: str


Any_ = SensorFrame | ActuatorCommand | Truth | CameraFix | Mode | Joystick | Heartbeat \
    | ParamsGet | ParamsDescribe | ParamsSet | Reply | Event | Status | Ready | Fault | Telemetry \
    | EStop

#: message type of each topic; key expressions under the run's prefix
TOPICS: dict[str, type] = {
    "sensor/frame": SensorFrame,
    "actuator/command": ActuatorCommand,
    "sim/truth": Truth,
    "camera/fix": CameraFix,  # camera -> communication server
    "robot/camera": CameraFix,  # communication server -> sensor server
    "supervisor/command": Supervisor,  # communication server -> controller
    "supervisor/reply": Reply,
    "event": Event,
    "status": Status,
    "telemetry": Telemetry,  # sensor server -> communication server, TELEMETRY_HZ
    "ready": Ready,
    "fault": Fault,  # communication server -> sensor server (allow_faults only)
    "safety/estop": EStop,  # communication server -> sensor server, straight
}
Topic = str

def _enc_hook(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise NotImplementedError(f"cannot encode {type(o).__name__}")


_ENC = msgspec.msgpack.Encoder(enc_hook=_enc_hook)
_DEC = msgspec.msgpack.Decoder(Any_)
_DEC_SUP = msgspec.json.Decoder(Supervisor | Fault | EStop)


def encode(msg: msgspec.Struct) -> bytes:
    """MessagePack bytes of a message (the bus encoding)."""
    return _ENC.encode(msg)


def decode(data: bytes) -> Any_:
    """A message from MessagePack bytes; raises :class:`MessageError`."""
    try:
        m = _DEC.decode(data)
    except (msgspec.DecodeError, msgspec.ValidationError) as e:
        raise MessageError(str(e)) from None
    if m.v != SCHEMA_VERSION:
        raise MessageError(f"schema version {m.v} (this program speaks {SCHEMA_VERSION})")
    return m


def decode_supervisor(data: bytes | str) -> Supervisor | Fault | EStop:
    """A supervising command from the operator station's JSON; raises :class:`MessageError`."""
    try:
        m = _DEC_SUP.decode(data)
    except (msgspec.DecodeError, msgspec.ValidationError) as e:
        raise MessageError(str(e)) from None
    if m.v != SCHEMA_VERSION:
        raise MessageError(f"schema version {m.v} (this program speaks {SCHEMA_VERSION})")
    return m


def json_schema(tp: type) -> dict:
    """JSON Schema of a message type (the recorder's channel schema)."""
    return msgspec.json.schema(tp)
