"""A small MCAP flight log (JSON channels) and its CSV export, for the console's stand-in robot.

The on-board system's recorder (issue 12) owns the real flight log; this module writes
the same kind of file for :class:`~gyrover.system.console.livesim.LiveSim`: one
channel per topic, ``message_encoding = "json"`` with a JSON-Schema, a chunk written
out every 100 ms, so that a killed process loses at most that. :func:`export_csv` writes
``trajectory.csv`` (the columns of ``gyrover run``) plus one CSV per topic.
"""

from __future__ import annotations

import csv
import io
import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from mcap.exceptions import EndOfFile, McapError
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from ...sim import COLUMNS

__all__ = ["FlightLog", "read_messages", "export_csv", "topic_csv", "topics_of", "topic_file_name",
           "LogError"]


class LogError(ValueError):
    """A log that cannot be read (one-line message)."""


def _schema(topic: str, fields: dict[str, str]) -> bytes:
    return json.dumps({"title": topic, "type": "object",
                       "properties": {k: {"type": v} for k, v in fields.items()}}).encode()


class FlightLog:
    """Append-only MCAP writer, safe to call from several threads.

    Parameters
    ----------
    path : Path
        The ``.mcap`` file to create.
    topics : dict[str, dict[str, str]]
        Topic -> {field: JSON-Schema type}.
    chunk_size : int
        Largest chunk [bytes].
    flush_period : float
        A chunk ends and reaches the file at least this often [s]: a reader of the live
        file, or of the file of a killed process, misses at most this much.
    """

    def __init__(self, path: Path, topics: dict[str, dict[str, str]], chunk_size: int = 262144,
                 flush_period: float = 0.1):
        self.path = Path(path)
        self._f = open(self.path, "wb")  # noqa: SIM115  (closed in close())
        self._w = Writer(self._f, chunk_size=chunk_size, compression=CompressionType.NONE)
        self._w.start(profile="", library="gyrover")
        self._ch: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        for topic, fields in topics.items():
            sid = self._w.register_schema(topic, "jsonschema", _schema(topic, fields))
            self._ch[topic] = self._w.register_channel(topic, "json", sid)
            self._seq[topic] = 0
        self._lock = threading.Lock()
        self._closed = False
        self._flush_every_ns = int(flush_period * 1e9)
        self._last_flush = time.monotonic_ns()

    def write(self, topic: str, t_ns: int, msg: dict) -> None:
        """Append ``msg`` (JSON-safe, finite numbers) on ``topic`` at log time ``t_ns``."""
        data = json.dumps(msg, allow_nan=False, separators=(",", ":")).encode()
        with self._lock:
            if self._closed:
                return
            self._seq[topic] += 1
            self._w.add_message(self._ch[topic], log_time=t_ns, data=data, publish_time=t_ns,
                                sequence=self._seq[topic])
            now = time.monotonic_ns()
            if now - self._last_flush >= self._flush_every_ns:
                self._w.flush()
                self._last_flush = now

    def close(self) -> None:
        with self._lock:
            if not self._closed:
                self._closed = True
                self._w.finish()
                self._f.close()


def read_messages(path: Path, topics: list[str] | None = None) -> Iterator[tuple[str, dict]]:
    """Yield ``(topic, message)`` in file order; raises :class:`LogError`.

    Reads record by record, so a log that is still being written, or whose writer was
    killed, reads back up to its last complete chunk.
    """
    channels: dict[int, str] = {}
    try:
        with open(path, "rb") as f:
            try:
                for r in StreamReader(f).records:
                    if isinstance(r, Channel):
                        channels[r.id] = r.topic
                    elif isinstance(r, Message):
                        topic = channels.get(r.channel_id)
                        if topic is not None and (topics is None or topic in topics):
                            yield topic, json.loads(r.data)
            except EndOfFile:  # an unfinished log: what was flushed
                return
    except OSError as e:
        raise LogError(f"{path}: cannot read ({e.strerror or e})") from None
    except (McapError, ValueError) as e:
        raise LogError(f"{path}: not a readable flight log ({e})") from None


def topic_file_name(topic: str) -> str:
    """The CSV file name of a topic: ``/operator/drive`` -> ``operator_drive``."""
    return topic.strip("/").replace("/", "_")


def topics_of(path: Path) -> list[str]:
    """The topics of a log, in the order their channels appear."""
    out: list[str] = []
    try:
        with open(path, "rb") as f:
            try:
                for r in StreamReader(f).records:
                    if isinstance(r, Channel) and r.topic not in out:
                        out.append(r.topic)
            except EndOfFile:
                pass
    except OSError as e:
        raise LogError(f"{path}: cannot read ({e.strerror or e})") from None
    except (McapError, ValueError) as e:
        raise LogError(f"{path}: not a readable flight log ({e})") from None
    return out


def topic_csv(path: Path, topic: str) -> str:
    """One topic of the log as CSV text (header: the union of the fields, in order)."""
    rows = [m for _t, m in read_messages(path, [topic])]
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    out = io.StringIO()
    w = csv.DictWriter(out, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (json.dumps(v) if isinstance(v, list | dict) else v) for k, v in r.items()})
    return out.getvalue()


def export_csv(path: Path, out_dir: Path) -> list[Path]:
    """Write ``trajectory.csv`` (columns :data:`gyrover.sim.COLUMNS`, from ``/state``) and
    one ``<topic>.csv`` per topic into ``out_dir``; returns the files written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    topics = topics_of(path)
    written = []
    traj = out_dir / "trajectory.csv"
    with open(traj, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(COLUMNS)
        for _t, m in read_messages(path, ["/state"]):
            w.writerow([repr(float(m[c])) for c in COLUMNS])
    written.append(traj)
    for t in topics:
        p = out_dir / (topic_file_name(t) + ".csv")
        p.write_text(topic_csv(path, t))
        written.append(p)
    return written
