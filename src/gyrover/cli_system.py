"""Command line of the live system: ``gyrover robot`` and ``gyrover log info|export|replay``."""

from __future__ import annotations

import json
import math
import secrets
import sys
from pathlib import Path

import click

from .cli import InputError, _print_summary, cli

__all__ = ["robot", "log"]

MODES = ("idle", "manual", "balance", "position", "line", "route", "safe_stop")


def _floats(text: str, n: int, what: str) -> tuple[float, ...]:
    try:
        v = tuple(float(x) for x in text.replace(" ", "").split(","))
    except ValueError:
        raise InputError(f"{what}: expected {n} comma-separated numbers, got {text!r}") from None
    if len(v) != n or not all(math.isfinite(x) for x in v):
        raise InputError(f"{what}: expected {n} finite comma-separated numbers, got {text!r}")
    return v


@cli.command(short_help="Start the on-board programs of Sec. 7 and run the robot.")
@click.option("--headless", is_flag=True,
              help="announce no operator console (the default; refused with --open)")
@click.option("--mode", type=click.Choice(MODES), default="balance", show_default=True,
              help="the supervisor's start mode (manual: the console's sticks drive)")
@click.option("--controller", default="improved", show_default=True, help="law name")
@click.option("--goal", help="position mode: x,y")
@click.option("--line", "line_", help="line mode: x1,y1,x2,y2")
@click.option("--waypoints", help='route mode: "x1,y1 x2,y2 ..."')
@click.option("--duration", type=float, default=20.0, show_default=True, help="[s]")
@click.option("--clock", type=click.Choice(("sim", "real")), default="real", show_default=True,
              help="real: the wall clock, live; sim: lockstep, as fast as the machine "
                   "goes, bit for bit the offline run")
@click.option("--engine", type=click.Choice(("numpy", "numba")), default="numba",
              show_default=True, help="kernel execution: compiled, or the numpy reference "
                                      "(the same bits, several times slower)")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="scenario key")
@click.option("--hardware", default="inproc", show_default=True, metavar="inproc|python:MOD:CLASS",
              help="the robot behind the sensor server: the simulated one, or a driver "
                   "(a gyrover.system.hardware.Hardware subclass; docs/system.md)")
@click.option("--seed", type=click.IntRange(min=0), help="random seed")
@click.option("--log", "log_path", type=click.Path(path_type=Path), help="flight log (MCAP)")
@click.option("--run-dir", type=click.Path(path_type=Path), help="run directory")
@click.option("--port", type=click.IntRange(0, 65535), default=0, show_default=True,
              help="communication server port on 127.0.0.1 (0: any free)")
@click.option("--token", envvar="GYROVER_TOKEN", show_envvar=True,
              help="console access token, at least 16 characters (default: random)")
@click.option("--truth-every", type=click.IntRange(min=1), default=1, show_default=True,
              help="record the simulator's true state every N periods")
@click.option("--circle", type=float, help="balance mode circles at the floor speed with "
              "this radius [m] (stays in the camera's view)")
@click.option("--allow-faults", is_flag=True, help="accept fault injections (tests)")
@click.option("--rt", is_flag=True, help="a dedicated machine: SCHED_FIFO for the sensor server "
              "and the controller, their memory locked (where permitted; docs/system.md)")
@click.option("--json", "as_json", is_flag=True, help="print the summary as JSON")
@click.option("--open", "open_console", is_flag=True,
              help="print the operator console's URL with its token (run directory "
                   "runs/<time>, log <run>/log.mcap unless given)")
def robot(headless, mode, controller, goal, line_, waypoints, duration, clock, engine, sets,
          hardware, seed, log_path, run_dir, port, token, truth_every, circle, allow_faults, rt,
          as_json, open_console) -> None:
    """Start the on-board programs (Sec. 7) as separate processes and run them."""
    import tempfile

    from pydantic import ValidationError

    from .scenario import ScenarioError, parse_sets
    from .system.config import RunConfig, scenario_of
    from .system.launcher import Launcher

    try:
        overrides = parse_sets(list(sets))
    except ScenarioError as e:
        raise InputError(str(e)) from None
    if seed is not None:
        overrides["seed"] = seed
    overrides.setdefault("realism", "paper")
    wp = None
    if waypoints is not None:
        try:
            from .control.route import parse_waypoints

            wp = tuple(tuple(map(float, p)) for p in parse_waypoints(waypoints))
        except ValueError as e:
            raise InputError(f"--waypoints: {e}") from None
    if goal is not None and mode != "position" or line_ is not None and mode != "line" \
            or wp is not None and mode != "route":
        raise InputError("--goal goes with --mode position, --line with line, "
                         "--waypoints with route")
    if headless and open_console:
        raise InputError("--headless and --open exclude each other")
    if token is not None and len(token) < 16:
        # the communication server refuses it; said here, before any program starts
        raise InputError("--token must have at least 16 characters")
    if open_console and run_dir is None:  # the console lists the runs beside this one
        import os
        import time

        run_dir = Path("runs") / time.strftime(f"%Y%m%d-%H%M%S-{os.getpid()}")
    if open_console and log_path is None:
        log_path = run_dir / "log.mcap"  # where the console serves it from
    # without --run-dir the run's folder (its config holds the token) is removed at the end
    temporary = run_dir is None
    rd = run_dir or Path(tempfile.mkdtemp(prefix="gyrover-run-"))
    if log_path is not None:
        log_path = log_path.resolve()
        try:
            log_path.parent.mkdir(parents=True, exist_ok=True)
            log_path.touch()
        except OSError as e:
            raise InputError(f"cannot write {str(log_path)!r}: {e.strerror or e}") from None
    try:
        rd.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"cannot create {str(rd)!r}: {e.strerror or e}") from None
    try:
        cfg = RunConfig(
            mode=mode, controller=controller,
            goal=_floats(goal, 2, "--goal") if goal else None,
            line=_floats(line_, 4, "--line") if line_ else None, waypoints=wp,
            sets=overrides, clock=clock, engine=engine, hardware=hardware,
            duration=duration, run_dir=str(rd.resolve()),
            sock_dir=tempfile.mkdtemp(prefix="gyr-", dir="/tmp"),
            log=str(log_path) if log_path else None, port=port,
            token=token or secrets.token_urlsafe(24), truth_every=truth_every,
            circle=circle, allow_faults=allow_faults, rt=rt)
        scenario_of(cfg)  # every key checked here, before any process starts
        from .system.hardware import HardwareError, driver_class

        try:
            driver_class(cfg.hardware)  # importable, a driver; not connected here
        except HardwareError as e:
            raise InputError(str(e)) from None
    except ValidationError as e:
        err = e.errors()[0]
        loc = ".".join(str(p) for p in err.get("loc", ())) or "value"
        raise InputError(f"{loc}: {err.get('msg', '')}") from None
    except ScenarioError as e:
        raise InputError(str(e)) from None
    if not as_json and not temporary:
        click.echo(f"run directory {cfg.run_dir}", err=True)
    if open_console:
        _announce_console(Path(cfg.run_dir), cfg.token)
    summary = Launcher(cfg).run()
    if temporary:
        if summary.get("ended") == "incomplete":  # the programs' logs say why: kept
            click.echo(f"run directory kept: {cfg.run_dir}", err=True)
        else:
            import shutil

            shutil.rmtree(cfg.run_dir, ignore_errors=True)
    if as_json:
        click.echo(json.dumps(summary, indent=2, allow_nan=False, default=str))
    else:
        keys = ("ended", "fell", "t_end", "max_abs_lean_error", "final_distance_to_goal",
                "recorded_messages", "wall_s")
        _print_summary({k: summary.get(k) for k in keys if k in summary}, title="robot")
    if summary.get("ended") in ("incomplete",):
        sys.exit(1)


def _announce_console(run_dir: Path, token: str) -> None:
    """Print the console's URL once the communication server has written comm.json."""
    import threading
    import time

    def wait() -> None:
        p = run_dir / "comm.json"
        for _ in range(1200):
            if p.is_file():
                try:
                    url = json.loads(p.read_text())["url"]
                except (OSError, ValueError, KeyError):
                    url = None
                if url:
                    click.echo(f"console: {url}console/?token={token}")
                    sys.stdout.flush()
                    return
            time.sleep(0.05)

    threading.Thread(target=wait, name="console-url", daemon=True).start()


@cli.group()
def log() -> None:
    """Read a flight log (MCAP): info, export to CSV, replay through a controller."""


def _read_all(path: Path):
    """The messages of a flight log and of the segments written after it by restarted
    recorders (``<log>.r1.mcap``, ...), in order."""
    from .system.recorder import LogError, read_run_log

    try:
        return list(read_run_log(path))
    except LogError as e:
        raise InputError(str(e)) from None


@log.command("info")
@click.argument("file", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="print as JSON (default: a table)")
def log_info(file: Path, as_json: bool) -> None:
    """Topics, message counts and the time span of a flight log."""
    msgs = _read_all(file)
    topics: dict[str, int] = {}
    t = [m.t for tp, m, _ in msgs if tp != "tf" and hasattr(m, "t")]
    for tp, _, _ in msgs:
        topics[tp] = topics.get(tp, 0) + 1
    from .system.recorder import log_segments

    info = {"file": str(file), "segments": [str(p) for p in log_segments(file)],
            "messages": len(msgs), "topics": topics,
            "t_first": min(t) if t else None, "t_last": max(t) if t else None}
    if as_json:
        click.echo(json.dumps(info, indent=2))
    else:
        _print_summary(info, title=f"flight log {file}")


@log.command("export")
@click.argument("file", type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), required=True,
              help="directory for the CSV files (created)")
def log_export(file: Path, out: Path) -> None:
    """trajectory.csv (gyrover run's columns, from the true state) and one CSV per topic."""
    from .system.export import export

    msgs = _read_all(file)
    try:
        written = export(msgs, out)
    except OSError as e:
        raise InputError(f"cannot write to {str(out)!r}: {e.strerror or e}") from None
    click.echo(json.dumps({"out": str(out), "files": written}, indent=2))


@log.command("replay")
@click.argument("file", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="print as JSON (default: a table)")
def log_replay(file: Path, as_json: bool) -> None:
    """Feed the recorded sensor frames to a controller; compare its commands."""
    from .system.export import replay

    msgs = _read_all(file)
    try:
        res = replay(msgs)
    except ValueError as e:
        raise InputError(str(e)) from None
    if as_json:
        click.echo(json.dumps(res, indent=2, allow_nan=False))
    else:
        _print_summary(res, title=f"replay of {file}")
