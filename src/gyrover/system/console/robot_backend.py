"""The console on the live on-board system: a backend over the communication server's bus
bridge (:class:`gyrover.system.comm_server.Bridge`), and the routes the communication
server mounts (``/console/``).

Console commands (:mod:`~gyrover.system.console.commands`) become supervising commands
of :mod:`gyrover.system.messages` (one client ``console``, increasing ``seq``):

=================  ==========================================================
console            on-board system
=================  ==========================================================
drive speed, turn  ``joystick`` speed = speed * speed_max [m/s],
                   turn_rate = turn * turn_rate_max [rad/s]; all zero: the
                   dead-man let-go (``deadman = false``) -> balance
mode balance       ``mode balance``
goto x, y          ``mode position``, goal [x, y]
line               ``mode line`` [x1, y1, x2, y2]
route              ``mode route`` waypoints
safe_stop          ``mode safe_stop``
estop              ``estop`` (any operator, a watcher too: straight to the
                   sensor server, latched; docs/system.md, "E-stop")
set values         ``params_set`` (the running law's gains)
preset             the paper's experiment as a mode (Sec. 7.1 balance, 7.2 goal
                   (0, 0), 7.3 the 5 m line from the robot's position along +x);
                   a real robot is not put back at a start
reset              ``estop`` with ``reset: true`` (the driver): the e-stop
                   unlatched (a real robot is not put back at a start)
heartbeat          ``heartbeat`` (the clock offset; not the link watchdog)
=================  ==========================================================

Telemetry: the true state (``sim/truth``, simulated robot) or the estimate
(``sensor/frame``), the applied command, the controller's status (mode, goal, line,
waypoints, counters) and the camera's latest fix.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import msgspec
from pydantic import BaseModel

from .commands import (
    CommandError,
    Drive,
    EStop,
    Goto,
    Heartbeat,
    Line,
    Preset,
    Reset,
    Route,
    SafeStop,
    SetMode,
    SetParams,
)

__all__ = ["BridgeBackend", "console_routes"]

_FIELDS = ("x", "y", "alpha", "beta", "gamma", "alpha_dot", "beta_dot", "gamma_dot")


class BridgeBackend:
    """The console's backend on the communication server's :class:`Bridge`.

    Parameters
    ----------
    bridge : gyrover.system.comm_server.Bridge
        The bus side of the communication server (same event loop as the console).
    run_dir : Path
        The run directory; its flight log is served when it is ``run_dir/log.mcap``.
    """

    def __init__(self, bridge, run_dir: Path):
        self.bridge = bridge
        self.run_dir = Path(run_dir)
        self._seq = 0
        self._limits = (1.5, 1.0)  # ManualGains defaults until the law says otherwise

    # ---------------------------------------------------------------- telemetry
    def latest(self) -> dict | None:
        L = self.bridge.latest
        src = L.get("truth") or L.get("frame")
        if src is None:
            return None
        st, cmd, frame, cam = L.get("status"), L.get("command"), L.get("frame"), L.get("camera")
        out = {"t": float(src.t), **{f: float(getattr(src, f)) for f in _FIELDS},
               "seq": int(src.seq), "mono_ns": int(src.mono_ns)}
        u = src if hasattr(src, "u1") else cmd
        out["u1"] = float(u.u1) if u is not None else 0.0
        out["u2"] = float(u.u2) if u is not None else 0.0
        out["plant"] = cmd.kind if cmd is not None else "off"
        mode = st.mode if st is not None else "-"
        out["mode"] = {"position": "goto"}.get(mode, mode)  # the console's name
        down = bool(frame.down) if frame is not None else False
        out["ended"] = ("fell" if getattr(src, "fallen", False) else "down") if down else None
        for ev in reversed(self.bridge.events):  # the sensor server ended the run
            if ev.get("kind") == "run_end":
                out["ended"] = str(ev.get("detail", {}).get("ended", "ended"))
                break
        out["goal"] = list(st.goal) if st is not None and st.goal else None
        out["line"] = list(st.line) if st is not None and st.line else None
        out["waypoints"] = [list(p) for p in st.waypoints] if st is not None and \
            st.waypoints else None
        out["carrot"] = None
        out["camera"] = [float(cam.x), float(cam.y)] if cam is not None and cam.in_view \
            else None
        stats = dict(st.counters) if st is not None else {}
        stats.update({f"comm_{k}": v for k, v in self.bridge.counters.items()})
        out["stats"] = stats
        for k, v in list(out.items()):  # never a NaN in JSON
            if isinstance(v, float) and not math.isfinite(v):
                out[k] = None
        return out

    # ----------------------------------------------------------------- commands
    def _translate(self, cmd: BaseModel) -> dict | None:
        if isinstance(cmd, Heartbeat):
            return {"type": "heartbeat", "station_ns": int(cmd.client_ms * 1e6)}
        if isinstance(cmd, Drive):
            if cmd.speed == 0.0 and cmd.turn == 0.0:
                return {"type": "joystick", "speed": 0.0, "turn_rate": 0.0, "deadman": False}
            vmax, wmax = self._limits
            return {"type": "joystick", "speed": cmd.speed * vmax,
                    "turn_rate": cmd.turn * wmax, "deadman": True}
        if isinstance(cmd, SetMode):
            return {"type": "mode", "mode": "balance"}
        if isinstance(cmd, Goto):
            return {"type": "mode", "mode": "position", "goal": [cmd.x, cmd.y]}
        if isinstance(cmd, Line):
            return {"type": "mode", "mode": "line", "line": [cmd.x1, cmd.y1, cmd.x2, cmd.y2]}
        if isinstance(cmd, Route):
            return {"type": "mode", "mode": "route", "waypoints": [list(p) for p in cmd.waypoints]}
        if isinstance(cmd, SafeStop):
            return {"type": "mode", "mode": "safe_stop"}
        if isinstance(cmd, EStop):
            return {"type": "estop"}
        if isinstance(cmd, SetParams):
            return {"type": "params_set", "values": dict(cmd.values)}
        if isinstance(cmd, Preset):
            if cmd.name == "balance":
                return {"type": "mode", "mode": "balance"}
            if cmd.name == "position":
                return {"type": "mode", "mode": "position", "goal": [0.0, 0.0]}
            m = self.latest() or {"x": 0.0, "y": 0.0}
            return {"type": "mode", "mode": "line",
                    "line": [m["x"], m["y"], m["x"] + 5.0, m["y"]]}
        if isinstance(cmd, Reset):  # a live robot is not put back: the e-stop's reset
            return {"type": "estop", "reset": True}
        raise CommandError(f"{type(cmd).__name__}: not supported by the on-board system")

    async def _send(self, msg: dict, client: str = "console", client_ms: float | None = None):
        self._seq += 1  # one counter: increasing for every page's name too
        msg = {**msg, "seq": self._seq}
        if client_ms is not None:  # the page's clock: the bridge checks the command's age
            msg["mono_ns"] = int(client_ms * 1e6)
        return await self.bridge.submit(f"console:{client}", json.dumps(msg, allow_nan=False))

    async def submit(self, cmd: BaseModel, client: str = "console") -> dict:
        """Forward one console command of page ``client`` (its own clock offset, from its
        heartbeats, and the command's age); raises :class:`CommandError` with the robot's
        reason when it is refused."""
        r = await self._send(self._translate(cmd), client, cmd.client_ms)
        if not r.ok:
            raise CommandError(r.error or "refused")
        return {"reply": msgspec.to_builtins(r.data)}

    async def describe_params(self) -> dict:
        r = await self._send({"type": "params_describe"})
        if not r.ok:
            return {}
        law = r.data.get("law") or "law"
        params = r.data.get("params", {})
        return {law: {k: {"value": v.get("value"), "description": v.get("description", "")}
                      for k, v in params.items()}}

    def close(self) -> None:
        pass


def console_routes(bridge, cfg) -> list:
    """The console, mounted at ``/console`` in the communication server's app.

    The communication server's one Guard covers it (the token exchange at
    ``/console/?token=``, the session, Host, Origin); its operators are the server's (one
    driver among the console's and the API's clients). It serves the runs in the run
    directory's parent.
    """
    from starlette.routing import Mount

    from .app import create_console_app

    backend = BridgeBackend(bridge, Path(cfg.run_dir))
    app = create_console_app(backend, host=cfg.host, operators=bridge.operators)
    return [Mount("/console", app=app)]
