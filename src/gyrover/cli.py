"""Command line: ``gyrover run|reproduce ...`` (also ``python -m gyrover``).

Bad input (unknown key, non-numeric or non-finite value, impossible parameter or
state, unreadable file) prints one line on stderr and exits with status 2.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

__all__ = ["cli", "main"]

# Written out so that ``gyrover --help`` imports no simulator (numba, sympy, the registry);
# tests/test_cli.py checks them against gyrover.tasks.
TASKS: tuple[str, ...] = ("balance", "position", "line", "route", "stand")
DISK_TASKS = tuple(t for t in TASKS if t != "stand")  # the studies run the disk model
LEAN_TOLERANCE = 0.02  # gyrover.tasks.LEAN_TOLERANCE [rad]
#: The registry's controllers per task, the first one the default (gyrover.control).
CONTROLLER_NAMES: dict[str, tuple[str, ...]] = {
    "balance": ("paper", "improved", "lqr", "none"),
    "position": ("paper", "paper-tanh", "improved", "none"),
    "line": ("paper", "paper-tanh", "improved", "none"),
    "route": ("paper", "improved", "none"),
    "stand": ("lqr", "nonlinear", "none"),
}


#: each task's default run length [s] (its scenario's ``duration``)
DURATIONS: dict[str, float] = {"balance": 15.0, "position": 40.0, "line": 40.0,
                               "route": 40.0, "stand": 20.0}


def _controllers_help() -> str:
    by: dict[tuple[str, ...], list[str]] = {}
    for task, names in CONTROLLER_NAMES.items():
        by.setdefault(names, []).append(task)
    return "; ".join(f"{', '.join(tasks)}: {' | '.join(names)}" for names, tasks in by.items()) \
        + " (the first is the default)"


def dumps(obj) -> str:
    """JSON text of a summary (``gyrover._json.dumps``: NaN and infinities as null)."""
    from ._json import dumps as _dumps

    return _dumps(obj)


class InputError(click.ClickException):
    """Bad user input: reported on one line, exit status 2."""

    exit_code = 2


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="gyrover")
def cli() -> None:
    """Gyrover: simulate the single-wheel robot of Ou & Xu and reproduce the paper."""


@cli.command()
@click.argument("task", type=click.Choice(TASKS))
@click.option("--scenario", type=click.Path(path_type=Path), help="scenario file (TOML)")
@click.option("--controller", default=None, help=_controllers_help())
@click.option("--robot", type=click.Choice(("disk", "full")), default=None,
              help="disk: the paper's model (Sec. 3); full: wheel, mechanism and flywheel "
                   "(default: the scenario's key robot, else disk)")
@click.option("--duration", type=float,
              help="run length [s] (default: "
                   + ", ".join(f"{t} {d:g}" for t, d in DURATIONS.items()) + ")")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="override a key")
@click.option("--seed", type=int, help="random seed")
@click.option("--waypoints", help='route waypoints "x1,y1 x2,y2 ..."')
@click.option("--out", type=click.Path(path_type=Path), help="write trajectory.csv, summary.json")
@click.option("--engine", type=click.Choice(("numba", "numpy")), default="numba",
              show_default=True, help="compiled engine, or the numpy reference loop")
@click.option("--json", "as_json", is_flag=True, help="print the summary as JSON")
def run(task, scenario, controller, robot, duration, sets, seed, waypoints, out, engine,
        as_json) -> None:
    """Simulate one run of TASK and summarise it."""
    from .run import run_scenario, write_outputs
    from .scenario import ScenarioError, load_scenario

    if controller is None:
        controller = CONTROLLER_NAMES[task][0]
    try:
        overrides = _overrides(sets, duration, seed, waypoints)
        sc = load_scenario(task, controller, file=scenario, overrides=overrides, robot=robot)
    except ScenarioError as e:
        raise InputError(str(e)) from None
    if sc.kind == "full":
        from .full.run import run_full, write_full_outputs

        result, write = run_full(sc, engine=engine), write_full_outputs
    else:
        result, write = run_scenario(sc, engine=engine), write_outputs
    if out is not None:
        try:
            write(result, out)
        except OSError as e:
            raise InputError(f"cannot write to {str(out)!r}: {e.strerror or e}") from None
    if as_json:
        click.echo(dumps(result.summary))
    else:
        _print_summary(result.summary)


def _overrides(sets, duration, seed, waypoints) -> dict:
    """Scenario keys from --set and the options that stand for keys."""
    from .scenario import parse_sets

    overrides: dict = parse_sets(list(sets))
    for key, value in (("duration", duration), ("seed", seed), ("waypoints", waypoints)):
        if value is not None:
            overrides[key] = value
    return overrides


def _print_summary(s: dict, title: str | None = None) -> None:
    """A summary as a two-column table (title: "task / controller" when it has them)."""
    from rich.console import Console
    from rich.table import Table

    if title is None and "task" in s and "controller" in s:
        title = f"{s['task']} / {s['controller']}"
    t = Table(title=title, show_header=False)
    for k, v in s.items():
        if title is not None and k in ("task", "controller"):
            continue
        if isinstance(v, dict):
            v = ", ".join(f"{a}={b:.4g}" if isinstance(b, float) else f"{a}={b}"
                          for a, b in v.items())
        elif isinstance(v, float):
            v = f"{v:.6g}"
        t.add_row(k, str(v))
    Console().print(t)


@cli.command(short_help="Run the paper's experiments of Sec. 7 and write the report.")
@click.option("--out", type=click.Path(path_type=Path), default=Path("report"),
              show_default=True, help="report directory")
@click.option("--quick", is_flag=True, help="shorter runs (for tests)")
def reproduce(out: Path, quick: bool) -> None:
    """Run the paper's experiments (Sec. 7) and write report.md / report.html with figures."""
    from .report.reproduce import reproduce as _reproduce

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"cannot create {str(out)!r}: {e.strerror or e}") from None
    path = _reproduce(out, quick=quick)
    click.echo(f"report written to {path}")


@cli.command()
@click.argument("task", type=click.Choice(DISK_TASKS))
@click.option("--controller", default="improved", show_default=True, help="controller name")
@click.option("--runs", type=click.IntRange(min=1), default=100, show_default=True,
              help="number of seeded variations")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="seed of the variations (run i uses a seed derived from it and i)")
@click.option("--mismatch", type=click.FloatRange(0, 1, max_open=True), default=0.1,
              show_default=True, help="relative spread of m, R, Ix in the plant")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="scenario key (realism defaults to paper)")
@click.option("--json", "as_json", is_flag=True, help="print the summary as JSON")
def robustness(task, controller, runs, seed, mismatch, sets, as_json) -> None:
    """Monte Carlo robustness: N seeded variations (noise, +-10 % m, R, Ix, start)."""
    from .scenario import parse_sets
    from .studies.robustness import robustness as _robustness

    try:
        overrides = parse_sets(list(sets))
        summary = _robustness(task, controller, runs=runs, seed=seed, overrides=overrides,
                              mismatch=mismatch, progress=not as_json)
    except ValueError as e:  # ScenarioError is a ValueError
        raise InputError(str(e)) from None
    if as_json:
        click.echo(dumps(summary))
    else:
        _print_summary(summary)


@cli.command()
def keys() -> None:
    """Print every scenario key with its default (the text of docs/scenarios.md)."""
    from .keys import keys_markdown

    click.echo(keys_markdown())


def _register_extensions() -> None:
    """Commands defined in other modules (studies: roa, sweep, robustness)."""
    import importlib

    for mod in ("gyrover.cli_study", "gyrover.cli_quicklook", "gyrover.cli_system",
                "gyrover.cli_console"):
        importlib.import_module(mod)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status (2 for bad input, one line on stderr)."""
    _register_extensions()
    try:
        cli.main(args=argv, prog_name="gyrover", standalone_mode=False)
    except click.ClickException as e:  # includes usage errors and InputError
        click.echo(f"gyrover: error: {e.format_message()}", err=True)
        return 2
    except click.exceptions.Abort:
        click.echo("gyrover: aborted", err=True)
        return 130
    except click.exceptions.Exit as e:
        return e.exit_code
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
