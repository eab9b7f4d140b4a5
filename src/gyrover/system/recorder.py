"""The flight recorder: every message on every topic to MCAP, crash-safe.

Channels: one per topic, JSON messages with the JSON Schema of their type
(:func:`gyrover.system.messages.json_schema`), and ``/tf`` with the robot's pose as
``foxglove.FrameTransform`` (frame ``world`` -> ``gyrover``: the wheel centre, rotation
from the heading alpha and the lean beta), so that Foxglove decodes and draws it. Log
time is the recorder's CLOCK_MONOTONIC at receipt, publish time the sender's ``mono_ns``.

Crash safety: the open chunk is closed and written to the operating system
(``Writer.flush``) every :data:`FLUSH_S`, and to the disk (``fsync``) every
:data:`FSYNC_S`; after ``kill -9`` of any program (the recorder too) the file reads back to
its last flushed chunk (:func:`read_log` tolerates the missing summary), so at most
FLUSH_S of messages is lost (FSYNC_S if the machine loses power). A restarted recorder
writes the next segment, ``<log>.r1.mcap``, ``.r2`` ...; :func:`read_run_log` (and
``gyrover log info|export|replay``) read a log with its segments, in order.
``python -m gyrover.system.recorder CONFIG`` runs the program.
"""

from __future__ import annotations

import json
import math
import os
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import msgspec
from mcap.writer import CompressionType, Writer

from . import messages as M
from .config import load_config
from .runtime import Program

__all__ = ["main", "read_log", "read_run_log", "log_segments", "FLUSH_S", "FSYNC_S",
           "FRAME_TRANSFORM_SCHEMA", "LogError"]

FLUSH_S = 0.1
#: the written chunks go to the disk (fsync) this often [s]
FSYNC_S = 1.0

#: foxglove.FrameTransform (JSON encoding), as Foxglove's schema describes it
FRAME_TRANSFORM_SCHEMA = {
    "title": "foxglove.FrameTransform",
    "description": "A transform between two reference frames in 3D space",
    "type": "object",
    "properties": {
        "timestamp": {"type": "object", "title": "time",
                      "properties": {"sec": {"type": "integer", "minimum": 0},
                                     "nsec": {"type": "integer", "minimum": 0,
                                              "maximum": 999999999}}},
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": {"type": "object", "title": "foxglove.Vector3",
                        "properties": {"x": {"type": "number"}, "y": {"type": "number"},
                                       "z": {"type": "number"}}},
        "rotation": {"type": "object", "title": "foxglove.Quaternion",
                     "properties": {"x": {"type": "number"}, "y": {"type": "number"},
                                    "z": {"type": "number"}, "w": {"type": "number"}}},
    },
}


class LogError(ValueError):
    """The file is not a readable flight log (one line)."""


def _quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def frame_transform(m: M.Truth, R: float) -> dict:
    """The wheel's pose: yaw alpha about Z, then the lean ``beta - pi/2`` about the
    contact line (the body x axis), centre at ``A + R (sin a cos b, -cos a cos b, sin b)``
    (conventions.md)."""
    a, b = m.alpha, m.beta
    qz = (math.cos(a / 2), 0.0, 0.0, math.sin(a / 2))
    lean = b - 0.5 * math.pi
    qx = (math.cos(-lean / 2), math.sin(-lean / 2), 0.0, 0.0)
    w, x, y, z = _quat_mul(qz, qx)
    cb = math.cos(b)
    sec, nsec = divmod(int(round(m.t * 1e9)), 1_000_000_000)
    return {"timestamp": {"sec": sec, "nsec": nsec}, "parent_frame_id": "world",
            "child_frame_id": "gyrover",
            "translation": {"x": m.x + R * math.sin(a) * cb, "y": m.y - R * math.cos(a) * cb,
                            "z": R * math.sin(b)},
            "rotation": {"x": x, "y": y, "z": z, "w": w}}


class _Log:
    def __init__(self, path: str, R: float) -> None:
        self.f = open(path, "wb")  # noqa: SIM115 - closed in close()
        self.w = Writer(self.f, compression=CompressionType.ZSTD, chunk_size=1 << 20)
        self.w.start(profile="", library="gyrover")
        self.channels: dict[str, int] = {}
        self.lock = threading.Lock()
        self.R = R
        self.count = 0
        self.enc = msgspec.json.Encoder()
        self.synced = time.monotonic()

    def channel(self, topic: str, schema_name: str, schema: dict) -> int:
        cid = self.channels.get(topic)
        if cid is None:
            sid = self.w.register_schema(name=schema_name, encoding="jsonschema",
                                         data=json.dumps(schema).encode())
            cid = self.w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
            self.channels[topic] = cid
        return cid

    def add(self, topic: str, msg) -> None:
        tp = type(msg)
        data = self.enc.encode(msg)
        log_ns = M.now_ns()
        with self.lock:
            cid = self.channels.get("/" + topic)
            if cid is None:  # the schema once per channel (building it costs ~10 ms)
                cid = self.channel("/" + topic, f"gyrover.{tp.__name__}", M.json_schema(tp))
            self.w.add_message(channel_id=cid, log_time=log_ns, publish_time=msg.mono_ns,
                               data=data, sequence=msg.seq & 0xFFFFFFFF)
            self.count += 1
            if isinstance(msg, M.Truth):
                fid = self.channel("/tf", "foxglove.FrameTransform", FRAME_TRANSFORM_SCHEMA)
                self.w.add_message(channel_id=fid, log_time=log_ns, publish_time=msg.mono_ns,
                                   data=json.dumps(frame_transform(msg, self.R)).encode(),
                                   sequence=msg.seq & 0xFFFFFFFF)

    def flush(self) -> None:
        with self.lock:
            self.w.flush()
            self.f.flush()
        now = time.monotonic()
        if now - self.synced >= FSYNC_S:
            os.fsync(self.f.fileno())  # outside the lock: the writers go on meanwhile
            self.synced = now

    def close(self) -> None:
        with self.lock:
            self.w.finish()
            self.f.close()


def main(argv: list[str] | None = None) -> int:
    from .config import scenario_of

    cfg = load_config((argv or sys.argv[1:])[0])
    prog = Program("recorder", cfg)
    if cfg.log is None:
        prog.close()
        return 0
    R = scenario_of(cfg).params.R
    path = cfg.log
    if os.environ.get("GYROVER_RESTARTED"):  # never overwrite what a killed recorder wrote
        path = str(_segment(path, len(log_segments(path))))  # the next segment
    log = _Log(path, R)
    last = [time.monotonic()]
    seen = [False]
    truth_k = [-1]
    run_ended = threading.Event()

    def on_msg(topic: str, data: bytes) -> None:
        last[0] = time.monotonic()
        try:
            msg = M.decode(data)
        except M.MessageError:
            return  # a malformed message is counted by its receiver; nothing to log
        log.add(topic, msg)
        if topic == "sensor/frame":
            seen[0] = True
        elif topic == "sim/truth":
            truth_k[0] = max(truth_k[0], msg.k)
        elif topic == "event" and msg.source == "sensor" and msg.kind == "run_end":
            run_ended.set()

    def confirm() -> None:
        # after the run's end, say which Truth has been written, until stopped: the sensor
        # server keeps its session (and its queued messages) open until it hears its last
        run_ended.wait()
        said = None
        while not prog.stopping:
            if truth_k[0] != said:  # events are reliable: say each new value once
                said = truth_k[0]
                prog.event("recorded", {"truth_k": said})
            prog.wait(0.02)

    threading.Thread(target=confirm, daemon=True).start()

    prog.bus.subscribe("**", on_msg, raw=True)
    prog.announce_ready(until=lambda: seen[0])
    while not prog.wait(FLUSH_S):
        log.flush()
    # drain: write what is still arriving, then close the file (summary and index)
    t_end = time.monotonic() + 2.0
    while time.monotonic() - last[0] < 0.2 and time.monotonic() < t_end:
        time.sleep(0.05)
    prog.bus.close()
    log.close()
    prog.stats.update(messages=log.count, log=path)
    prog.bus = _Closed(prog.bus)
    prog.close()
    return 0


class _Closed:
    """Stands for the bus once it is closed (for the program's stats)."""

    def __init__(self, bus) -> None:
        self.decode_errors = bus.decode_errors
        self.topics = list(bus.topics)

    def close(self) -> None:
        pass


def _segment(path: str | Path, n: int) -> Path:
    p = str(path)
    return Path(f"{p[:-5] if p.endswith('.mcap') else p}.r{n}.mcap")


def log_segments(path: str | Path) -> list[Path]:
    """A flight log and the segments its restarted recorders wrote after it, in order."""
    out, n = [Path(path)], 1
    while _segment(path, n).exists():
        out.append(_segment(path, n))
        n += 1
    return out


def read_run_log(path: str | Path) -> Iterator[tuple[str, object, int]]:
    """:func:`read_log` over a log and its segments (:func:`log_segments`), in order."""
    for p in log_segments(path):
        yield from read_log(p)


def read_log(path: str | Path) -> Iterator[tuple[str, object, int]]:
    """Every message of a flight log as (topic, message, log_time_ns), in file order.

    Reads a file that was not closed (a killed recorder) up to its last complete chunk.
    Raises :class:`LogError` if the file cannot be read at all.
    """
    from mcap.reader import NonSeekingReader

    p = Path(path)
    try:
        f = p.open("rb")
    except OSError as e:
        raise LogError(f"cannot read {str(p)!r}: {e.strerror or e}") from None
    dec = {}
    with f:
        if f.read(8) != b"\x89MCAP0\r\n":
            raise LogError(f"{str(p)!r} is not an MCAP file")
        f.seek(0)
        try:
            reader = NonSeekingReader(f)
            it = reader.iter_messages(log_time_order=False)
            while True:
                try:
                    schema, channel, message = next(it)
                except StopIteration:
                    break
                except Exception:  # noqa: BLE001 - a truncated tail ends the log
                    break
                topic = channel.topic.lstrip("/")
                if topic == "tf":
                    yield topic, json.loads(message.data), message.log_time
                    continue
                d = dec.get(topic)
                if d is None:
                    d = dec[topic] = msgspec.json.Decoder(M.Any_)
                yield topic, d.decode(message.data), message.log_time
        except LogError:
            raise
        except Exception as e:  # noqa: BLE001
            raise LogError(f"{str(p)!r} is not a readable MCAP flight log: {e}") from None


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
