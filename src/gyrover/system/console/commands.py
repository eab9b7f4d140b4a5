"""Operator commands the console accepts, validated before they reach the robot.

Every message from the browser is one JSON object with a ``type``; :func:`parse_command`
turns it into one of the immutable pydantic models below or raises
:class:`CommandError` with a one-line message (unknown type, unknown field,
non-numeric or non-finite value, out-of-range value). Nothing reaches the backend
unvalidated. Units are SI (m, rad, rad/s); the joystick axes are normalised to
[-1, 1].
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

__all__ = [
    "CommandError", "Command", "parse_command", "Drive", "SetMode", "Goto", "Line", "Route",
    "EStop", "SafeStop", "SetParams", "Preset", "Reset", "TakeControl", "Heartbeat",
    "MAX_WAYPOINTS", "FIELD_LIMIT",
]

#: Largest coordinate accepted on the map [m]: well beyond the camera's field.
FIELD_LIMIT = 1000.0
MAX_WAYPOINTS = 32

Coord = Annotated[float, Field(ge=-FIELD_LIMIT, le=FIELD_LIMIT, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Axis = Annotated[float, Field(ge=-1.0, le=1.0, allow_inf_nan=False)]


class CommandError(ValueError):
    """A command that is not acceptable (one-line message); nothing was changed."""


class _Cmd(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", strict=False)
    #: the page's monotonic clock at send [ms] (performance.now()); with its heartbeats'
    #: clock offset the on-board system refuses a command older than 1 s (stale)
    client_ms: Finite | None = None


class Drive(_Cmd):
    """Manual drive from the joysticks (dead-man: all zero means "let go" -> balance).

    ``speed`` scales the forward speed (left stick, vertical), ``turn`` the turning
    rate alpha_dot (right stick, horizontal; positive turns left, counter-clockwise).
    """

    type: Literal["drive"]
    speed: Axis = 0.0
    turn: Axis = 0.0


class SetMode(_Cmd):
    """Switch to balance (the one mode that needs no argument)."""

    type: Literal["mode"]
    mode: Literal["balance"]


class Goto(_Cmd):
    """Position control to the goal ``(x, y)`` (Sec. 5)."""

    type: Literal["goto"]
    x: Coord
    y: Coord


class Line(_Cmd):
    """Line tracking along P1 = (x1, y1) -> P2 = (x2, y2) (Sec. 6)."""

    type: Literal["line"]
    x1: Coord
    y1: Coord
    x2: Coord
    y2: Coord


class Route(_Cmd):
    """Route through waypoints (Sec. 7.3, Fig. 5)."""

    type: Literal["route"]
    waypoints: Annotated[list[tuple[Coord, Coord]], Field(min_length=2, max_length=MAX_WAYPOINTS)]


class EStop(_Cmd):
    """Emergency stop: any operator, a watcher too, never rate limited. On board it is
    latched by the sensor server, which lays the robot down (docs/system.md, "E-stop");
    the stand-in switches the motors off."""

    type: Literal["estop"]


class SafeStop(_Cmd):
    """Safe stop: slow down and lay the robot onto its side."""

    type: Literal["safe_stop"]


class SetParams(_Cmd):
    """Change gains or parameters at run time (all or nothing)."""

    type: Literal["set"]
    values: Annotated[dict[str, Finite], Field(min_length=1, max_length=64)]


class Preset(_Cmd):
    """One of the paper's three experiments (Sec. 7.1-7.3): balance, position, line."""

    type: Literal["preset"]
    name: Literal["balance", "position", "line"]


class Reset(_Cmd):
    """Put the robot back at its start (after a fall or a stop)."""

    type: Literal["reset"]


class TakeControl(_Cmd):
    """Ask to become the driving operator (only one drives; the others watch)."""

    type: Literal["take_control"]


class Heartbeat(_Cmd):
    """The page's heartbeat: its monotonic clock [ms] for the link's clock offset."""

    type: Literal["heartbeat"]
    client_ms: Finite = 0.0  # required in effect: the heartbeat is the clock


Command = Annotated[
    Drive | SetMode | Goto | Line | Route | EStop | SafeStop | SetParams | Preset | Reset
    | TakeControl | Heartbeat,
    Field(discriminator="type"),
]
_ADAPTER: TypeAdapter = TypeAdapter(Command)


def parse_command(obj: object) -> BaseModel:
    """Validate one decoded JSON message; raises :class:`CommandError` (one line)."""
    if not isinstance(obj, dict):
        raise CommandError("a command must be a JSON object with a 'type'")
    try:
        return _ADAPTER.validate_python(obj)
    except ValidationError as e:
        err = e.errors()[0]
        loc = list(err.get("loc", ()))
        if loc and loc[0] == obj.get("type"):  # the union's tag comes first
            loc = loc[1:]
        where = ".".join(str(p) for p in loc)
        msg = err.get("msg", "invalid")
        if err.get("type") == "union_tag_invalid":
            msg = f"unknown command type {obj.get('type')!r}"
            where = ""
        elif err.get("type") == "union_tag_not_found":
            msg = "a command needs a 'type'"
            where = ""
        raise CommandError(f"{where}: {msg}" if where else msg) from None
