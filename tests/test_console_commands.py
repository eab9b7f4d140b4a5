"""Operator commands: every bad message gets a one-line CommandError, nothing else."""

import math

import pytest

from gyrover.system.console.commands import (
    CommandError,
    Drive,
    Goto,
    Line,
    Route,
    SetParams,
    parse_command,
)


def test_good_commands_parse_to_their_models():
    assert parse_command({"type": "drive", "speed": 0.5, "turn": -1}) == Drive(
        type="drive", speed=0.5, turn=-1.0)
    assert isinstance(parse_command({"type": "goto", "x": 3, "y": "4"}), Goto)
    assert isinstance(parse_command({"type": "line", "x1": 0, "y1": 0, "x2": 5, "y2": 0}), Line)
    r = parse_command({"type": "route", "waypoints": [[0, 0], [4, 0], [4, 4]]})
    assert isinstance(r, Route) and r.waypoints[2] == (4.0, 4.0)
    assert parse_command({"type": "set", "values": {"kp": 30}}) == SetParams(
        type="set", values={"kp": 30.0})


@pytest.mark.parametrize("msg, words", [
    ({"type": "launch_missiles"}, "unknown command type"),
    ({"speed": 1}, "a command needs a 'type'"),
    ([1, 2], "JSON object"),
    ("estop", "JSON object"),
    ({"type": "drive", "speed": 1.5}, "speed"),
    ({"type": "drive", "speed": math.nan}, "finite"),
    ({"type": "drive", "speed": math.inf}, "finite"),
    ({"type": "drive", "speed": "fast"}, "speed"),
    ({"type": "drive", "speed": 0.1, "boost": 1}, "boost"),
    ({"type": "goto", "x": 1}, "y"),
    ({"type": "goto", "x": 1e9, "y": 0}, "x"),
    ({"type": "route", "waypoints": [[0, 0]]}, "waypoints"),
    ({"type": "route", "waypoints": [[0, 0]] * 33}, "waypoints"),
    ({"type": "set", "values": {}}, "values"),
    ({"type": "set", "values": {"kp": "abc"}}, "values"),
    ({"type": "set", "values": {"kp": math.nan}}, "values"),
    ({"type": "preset", "name": "moon"}, "name"),
    ({"type": "mode", "mode": "turbo"}, "mode"),
])
def test_bad_commands_are_refused_with_one_line(msg, words):
    with pytest.raises(CommandError) as e:
        parse_command(msg)
    text = str(e.value)
    assert "\n" not in text and words in text
