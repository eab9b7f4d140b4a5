"""The schema module: typed, versioned messages; bad bytes are an error, never a crash."""

import math

import msgspec
import pytest

from gyrover.system import messages as M


def test_roundtrip_is_exact():
    f = M.SensorFrame(k=3, t=0.003, x=0.1, y=-1e-300, alpha=math.pi, beta=1.5707963267948966,
                      gamma=2.0 / 3.0, alpha_dot=0.5, beta_dot=-0.0, gamma_dot=7.76, seq=9,
                      mono_ns=123)
    g = M.decode(M.encode(f))
    assert g == f and type(g) is M.SensorFrame
    assert math.copysign(1.0, g.beta_dot) == -1.0  # bit-exact floats on the bus


@pytest.mark.parametrize("data", [b"", b"\x00\x01", M.encode(M.Ready(name="x"))[:-1],
                                  msgspec.msgpack.encode({"type": "nope"}),
                                  msgspec.msgpack.encode({"type": "ready"})])
def test_malformed_bytes_raise_message_error(data):
    with pytest.raises(M.MessageError):
        M.decode(data)


def test_other_schema_version_is_rejected():
    data = msgspec.msgpack.encode({"type": "ready", "name": "x", "v": 2})
    with pytest.raises(M.MessageError, match="schema version 2"):
        M.decode(data)


def test_supervisor_json_unknown_field_and_type():
    assert isinstance(M.decode_supervisor('{"type": "mode", "mode": "balance", "seq": 1}'),
                      M.Mode)
    for bad in ('{"type": "mode", "mode": "balance", "bogus": 1}', '{"type": "shell"}',
                '{"type": "joystick", "speed": "fast", "turn_rate": 0}', "not json"):
        with pytest.raises(M.MessageError):
            M.decode_supervisor(bad)


def test_every_topic_has_a_json_schema():
    for tp in M.TOPICS.values():
        for t in getattr(tp, "__args__", (tp,)):
            s = M.json_schema(t)
            assert "$defs" in s or "properties" in s


def test_telemetry_nests_the_per_period_messages_bit_exact():
    f = M.SensorFrame(k=7, t=0.007, x=0.1, y=-0.2, alpha=0.3, beta=1.5, gamma=2.0,
                      alpha_dot=0.1 + 0.2, beta_dot=-1e-300, gamma_dot=10.0)
    tr = M.Truth(k=7, t=0.007, **{n: getattr(f, n) for n in M.STATE_FIELDS}, u1=0.5,
                 u2=-0.25, kind="torque")
    m = M.Telemetry(k=7, t=0.007, frame=f, truth=tr)
    back = M.decode(M.encode(m))
    assert back == m and back.command is None and back.frame.alpha_dot == 0.1 + 0.2
    d = msgspec.to_builtins(m)
    del d["frame"]
    with pytest.raises(M.MessageError, match="frame"):  # a telemetry without its frame
        M.decode(msgspec.msgpack.encode(d))


@pytest.mark.parametrize("c_k,k,last_k,late", [
    (None, 5, 3, False),  # nothing received yet
    (4, 5, 3, True),      # the answer to frame 4 came during period 5: it applies now
    (3, 5, 3, False),     # already applied
    (5, 5, 3, False),     # on time: not late (taken by the wait itself)
    (2, 5, 3, False),     # older than the command applied
])
def test_a_late_answer_applies_at_the_next_period_unless_it_is_stale(c_k, k, last_k, late):
    from gyrover.system.sensor_server import is_late_answer

    c = None if c_k is None else M.ActuatorCommand(k=c_k, kind="torque", u1=0.0, u2=0.0)
    assert is_late_answer(c, k, last_k) is late
