"""Flight-log export (CSV) and replay (recorded sensor frames through a controller)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import msgspec
import numpy as np

from . import messages as M

__all__ = ["export", "replay", "trajectory"]

TRAJ_COLUMNS = ("t", *M.STATE_FIELDS, "u1", "u2")


def trajectory(msgs) -> np.ndarray:
    """(T, 11) rows of the true state and applied input (``gyrover run``'s columns), one
    per recorded Truth message, in sample order."""
    rows = {}
    for tp, m, _ in msgs:
        if tp == "sim/truth":
            rows[m.k] = [m.t, *(getattr(m, f) for f in M.STATE_FIELDS), m.u1, m.u2]
    return np.array([rows[k] for k in sorted(rows)]) if rows else np.zeros((0, 11))


def export(msgs, out: str | Path) -> list[str]:
    """Write ``trajectory.csv`` and one ``<topic>.csv`` per topic into ``out``."""
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    tr = trajectory(msgs)
    np.savetxt(d / "trajectory.csv", tr, delimiter=",", header=",".join(TRAJ_COLUMNS),
               comments="", fmt="%.17g")
    written = ["trajectory.csv"]
    by_topic: dict[str, list] = {}
    for tp, m, log_ns in msgs:
        row = m if isinstance(m, dict) else msgspec.to_builtins(m)
        by_topic.setdefault(tp, []).append({"log_time_ns": log_ns, **_flat(row)})
    for tp, rows in sorted(by_topic.items()):
        cols: list[str] = []
        for r in rows:
            for c in r:
                if c not in cols:
                    cols.append(c)
        name = tp.replace("/", "_") + ".csv"
        with (d / name).open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=cols)
            w.writeheader()
            for r in rows:
                w.writerow(r)
        written.append(name)
    return written


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and prefix == "":
            out.update(_flat(v, key + "."))
        elif isinstance(v, dict | list):
            out[key] = json.dumps(v)
        else:
            out[key] = v
    return out


def replay(msgs) -> dict:
    """Feed the recorded sensor frames (and supervising commands, in log order) to a fresh
    controller and compare its commands with the recorded ones, frame by frame."""
    from .config import RunConfig, scenario_of
    from .controller import ModeMachine

    cfg = None
    for tp, m, _ in msgs:
        if tp == "event" and m.kind == "start" and "config" in m.detail:
            cfg = RunConfig(**m.detail["config"])
            break
    if cfg is None:
        raise ValueError("the log has no start event with the run's configuration")
    cfg = cfg.model_copy(update={"link_timeout": 1e9})
    mm = ModeMachine(cfg, scenario_of(cfg))
    recorded = {m.k: m for tp, m, _ in msgs if tp == "actuator/command"}
    n = same = 0
    max_diff = 0.0
    first_diff = None
    for tp, m, _ in msgs:
        if tp == "supervisor/command":
            mm.submit(m)
        elif tp == "sensor/frame":
            if m.safety or m.k not in recorded:
                continue
            kind, u = mm.step(m, 0)
            rc = recorded[m.k]
            d = max(abs(u[0] - rc.u1), abs(u[1] - rc.u2))
            n += 1
            if d == 0.0 and kind == rc.kind:
                same += 1
            elif first_diff is None:
                first_diff = m.k
            max_diff = max(max_diff, float(d))
    return {"frames": n, "identical": same, "max_abs_difference": max_diff,
            "first_different_k": first_diff}
