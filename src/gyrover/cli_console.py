"""``gyrover console``: the operator station on the stand-in live robot.

Starts :class:`~gyrover.system.console.livesim.LiveSim` and serves the console on
``--host`` (127.0.0.1 by default; another address only with ``--tls-cert`` and
``--tls-key``), prints the URL with this start's access token, and stops cleanly on
SIGINT/SIGTERM (closed log, ``summary.json`` in the run directory).
"""

from __future__ import annotations

import ipaddress
import json
import math
import os
import signal
import socket
import sys
import time
from pathlib import Path

import click

from .cli import InputError, cli

__all__ = ["console", "serve"]


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _bind(host: str, port: int) -> socket.socket:
    from .system.comm_server import listen_socket

    try:
        return listen_socket(host, port)
    except OSError as e:
        raise InputError(f"cannot listen on {host}:{port}: {e.strerror or e}") from None


def serve(backend, *, host: str, port: int, runs_root: Path, tls_cert: Path | None = None,
          tls_key: Path | None = None, open_browser: bool = False, duration: float | None = None,
          out=sys.stdout) -> None:
    """Serve the console for ``backend`` until SIGINT/SIGTERM (or ``duration`` seconds)."""
    import uvicorn

    from .system.console.app import create_console_app
    from .system.security import MAX_BODY, new_token

    tls = tls_cert is not None
    sock = _bind(host, port)
    port = sock.getsockname()[1]
    token = new_token()
    app = create_console_app(backend, token=token, host=host, tls=tls,
                             runs_root=runs_root)
    config = uvicorn.Config(app, log_level="warning", ssl_certfile=tls_cert, ssl_keyfile=tls_key,
                            ws="websockets-sansio", lifespan="off", access_log=False,
                            ws_max_size=MAX_BODY)
    server = uvicorn.Server(config)

    def stop(*_a) -> None:
        server.should_exit = True

    # stop cleanly from the moment the URL is out (uvicorn installs its own handlers later)
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    hostpart = f"[{host}]" if ":" in host else host
    url = f"{'https' if tls else 'http'}://{hostpart}:{port}/?token={token}"
    print(f"console: {url}", file=out, flush=True)
    print(f"run: {backend.run_dir}", file=out, flush=True)
    if open_browser:
        import webbrowser

        webbrowser.open(url)
    if duration is not None:
        import threading

        t = threading.Timer(duration, stop)
        t.daemon = True
        t.start()
    try:
        server.run(sockets=[sock])
    finally:
        sock.close()


@cli.command()
@click.option("--host", default="127.0.0.1", show_default=True,
              help="address to listen on (beyond loopback only with --tls-cert/--tls-key)")
@click.option("--port", default=8765, show_default=True, type=int, help="0: any free port")
@click.option("--runs", "runs_root", default="runs", show_default=True,
              type=click.Path(path_type=Path), help="directory of the run directories")
@click.option("--tls-cert", type=click.Path(path_type=Path), help="TLS certificate (PEM)")
@click.option("--tls-key", type=click.Path(path_type=Path), help="TLS private key (PEM)")
@click.option("--open", "open_browser", is_flag=True, help="also open the page in a browser")
@click.option("--time-scale", default=1.0, show_default=True, type=float,
              help="simulated seconds per real second")
@click.option("--duration", type=float, help="stop after this many seconds")
@click.option("--engine", type=click.Choice(("numpy", "numba")), default="numpy",
              show_default=True, help="how the engine's stages run (the same bits)")
def console(host, port, runs_root, tls_cert, tls_key, open_browser, time_scale, duration,
            engine) -> None:
    """Serve the operator console on a simulated live robot (stand-in for `gyrover robot`)."""
    from .system.console.livesim import LiveSim

    if not 0 <= port <= 65535:
        raise InputError(f"--port must be in 0..65535, got {port}")
    if not (math.isfinite(time_scale) and 0 < time_scale <= 10):
        raise InputError(f"--time-scale must be in (0, 10], got {time_scale}")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise InputError(f"--duration must be > 0, got {duration}")
    if (tls_cert is None) != (tls_key is None):
        raise InputError("--tls-cert and --tls-key go together")
    for p in (tls_cert, tls_key):
        if p is not None and not p.is_file():
            raise InputError(f"cannot read {p}")
    if not _is_loopback(host) and tls_cert is None:
        raise InputError(f"--host {host} is beyond loopback: give --tls-cert and --tls-key")
    run_dir = Path(runs_root) / time.strftime(f"%Y%m%d-%H%M%S-{os.getpid()}")
    try:
        backend = LiveSim(run_dir, time_scale=time_scale, engine=engine)
    except OSError as e:
        raise InputError(f"cannot create the run directory {run_dir}: {e.strerror or e}") from None
    backend.start()
    t0 = time.monotonic()
    try:
        serve(backend, host=host, port=port, runs_root=Path(runs_root), tls_cert=tls_cert,
              tls_key=tls_key, open_browser=open_browser, duration=duration)
    finally:
        backend.close()
        L = backend.latest() or {}
        summary = {"run": run_dir.name, "wall_s": round(time.monotonic() - t0, 3),
                   "sim_t": L.get("t"), "mode": L.get("mode"), "ended": L.get("ended"),
                   "final": {k: L.get(k) for k in ("x", "y", "alpha", "beta")},
                   "stats": backend.stats}
        (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False)
                                              + "\n")
