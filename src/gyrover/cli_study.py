"""Study commands: ``gyrover roa TASK`` and ``gyrover sweep TASK`` (see :mod:`gyrover.studies`).

Registered on :data:`gyrover.cli.cli` when :mod:`gyrover.cli` starts. Bad input (unknown
parameter or key, malformed range such as ``k3=2:1:x``, non-finite values, unreachable
Dask scheduler) prints one line on stderr and exits with status 2.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from .cli import LEAN_TOLERANCE, TASKS, InputError, cli, dumps

__all__ = ["roa", "sweep"]

STUDY_TASKS = TASKS


def _common(f):
    opts = [
        click.option("--controller", default="paper", show_default=True,
                     help="controller name (paper | paper-tanh | improved)"),
        click.option("--duration", type=float, help="run length [s] (default: the scenario's)"),
        click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
                     help="scenario key (gains, model, control_period, beta_min, goal...)"),
        click.option("--seed", type=int, default=0, show_default=True, help="base seed"),
        click.option("--dask", "dask_address", metavar="ADDRESS",
                     help="run on a Dask cluster (scheduler address, e.g. tcp://host:8786)"),
        click.option("--chunk-size", type=click.IntRange(min=1), help="runs per chunk"),
        click.option("--out", type=click.Path(path_type=Path),
                     help="write figures (PNG), summary.json and the maps (.npz)"),
        click.option("--json", "as_json", is_flag=True, help="print the summary as JSON"),
        click.option("--progress/--no-progress", default=None,
                     help="progress bar on stderr (default: when stderr is a terminal)"),
    ]
    for o in reversed(opts):
        f = o(f)
    return f


def _stop_option(f):
    return click.option(
        "--stop-at-goal", is_flag=True,
        help="tracking: end each run at the goal (faster; success = reached the goal "
             "without falling before it)")(f)


def _overrides(sets, duration) -> dict:
    from .scenario import ScenarioError, parse_sets

    try:
        ov: dict = parse_sets(list(sets))
    except ScenarioError as e:
        raise InputError(str(e)) from None
    if duration is not None:
        if not duration > 0 or duration != duration or duration == float("inf"):
            raise InputError(f"--duration must be a finite number > 0, got {duration!r}")
        ov["duration"] = duration
    return ov


def _grid(spec: str | None, what: str):
    from .studies.grids import parse_grid

    if spec is None:
        return None
    try:
        return parse_grid(spec, what)
    except ValueError as e:
        raise InputError(str(e)) from None


def _run_study(fn, *args, **kwargs):
    from .scenario import ScenarioError

    try:
        return fn(*args, **kwargs)
    except (ScenarioError, ValueError) as e:
        raise InputError(str(e)) from None
    except (OSError, TimeoutError) as e:
        if kwargs.get("dask") is not None:
            raise InputError(f"cannot reach the Dask scheduler {kwargs['dask']!r}: {e}") from None
        raise


def _progress_flag(flag: bool | None) -> bool:
    return sys.stderr.isatty() if flag is None else flag


def _write(out: Path, result: dict, figure, name: str) -> list[Path]:
    import numpy as np

    try:
        out.mkdir(parents=True, exist_ok=True)
        paths = [figure(result, out / f"{name}.png")]
        (out / "summary.json").write_text(dumps(result["summary"]) + "\n")
        arrays = {k: v for k, v in result.items() if isinstance(v, np.ndarray)}
        arrays |= {f"axis_{k}": v for k, v in result["axes"].items()}
        np.savez_compressed(out / f"{name}.npz", **arrays)
        paths += [out / "summary.json", out / f"{name}.npz"]
    except OSError as e:
        raise InputError(f"cannot write to {str(out)!r}: {e.strerror or e}") from None
    return paths


def _print_table(title: str, summary: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title=title, show_header=False)
    for k, v in summary.items():
        if isinstance(v, dict):
            v = ", ".join(f"{a}={b}" for a, b in v.items())
        elif isinstance(v, float):
            v = f"{v:.6g}"
        elif isinstance(v, list):
            v = ", ".join(f"{x:.4g}" if isinstance(x, float) else str(x) for x in v)
        t.add_row(k, str(v))
    Console().print(t)


@cli.command()
@click.argument("task", type=click.Choice(STUDY_TASKS))
@click.option("--beta0-offset", metavar="LO:HI:N",
              help="balance: grid of beta(0) - pi/2 [rad] (default -1.2:1.2:25)")
@click.option("--beta-dot0", metavar="LO:HI:N",
              help="balance: grid of beta_dot(0) [rad/s] (default -2:2:25)")
@click.option("--alpha-dot0", metavar="LO:HI:N",
              help="balance: grid of alpha_dot(0) [rad/s], zeros dropped (default -2:2:8)")
@click.option("--x0", "x0_spec", metavar="LO:HI:N", help="tracking: grid of start x [m]")
@click.option("--y0", "y0_spec", metavar="LO:HI:N", help="tracking: grid of start y [m]")
@click.option("--alpha0", "alpha0_spec", metavar="LO:HI:N|A,B,..",
              help="tracking: start headings [rad] (default -pi,-pi/2,0,pi/2)")
@click.option("--tol", type=float, default=LEAN_TOLERANCE, show_default=True,
              help="balance: convergence tolerance on |beta(T) - pi/2| [rad]")
@_stop_option
@_common
def roa(task, beta0_offset, beta_dot0, alpha_dot0, x0_spec, y0_spec, alpha0_spec, tol,
        stop_at_goal, controller, duration, sets, seed, dask_address, chunk_size, out,
        as_json, progress) -> None:
    """Map the region of attraction of a controller for TASK.

    balance: convergence over a grid of (beta0 - pi/2, beta_dot0, alpha_dot0), gamma_dot0
    the steady-turn rate, compared with the domain D of Prop. 1 (sigma < pi/2).
    position|line|route: success over the start position (x0, y0) and heading alpha0.
    """
    from .studies import figures, grids
    from .studies.roa import roa_balance, roa_tracking

    ov = _overrides(sets, None)
    if not (tol > 0 and tol < 3.2):
        raise InputError(f"--tol must lie in (0, pi), got {tol!r}")
    kw = dict(duration=duration, overrides=ov, seed=seed, dask=dask_address,
              chunk_size=chunk_size, progress=_progress_flag(progress))
    if duration is not None and not (0 < duration < float("inf")):
        raise InputError(f"--duration must be a finite number > 0, got {duration!r}")
    if task == "balance":
        if stop_at_goal:
            raise InputError("--stop-at-goal applies to tracking tasks (balance has no goal)")
        for name, v in (("--x0", x0_spec), ("--y0", y0_spec), ("--alpha0", alpha0_spec)):
            if v is not None:
                raise InputError(f"{name} is a tracking option; balance maps use "
                                 f"--beta0-offset, --beta-dot0, --alpha-dot0")
        grids = {k: g for k, g in (("beta0_offset", _grid(beta0_offset, "--beta0-offset")),
                                   ("beta_dot0", _grid(beta_dot0, "--beta-dot0")),
                                   ("alpha_dot0", _grid(alpha_dot0, "--alpha-dot0")))
                 if g is not None}
        res = _run_study(roa_balance, controller, tol=tol, **grids, **kw)
        fig = figures.roa_balance_figure
    else:
        for name, v in (("--beta0-offset", beta0_offset), ("--beta-dot0", beta_dot0),
                        ("--alpha-dot0", alpha_dot0)):
            if v is not None:
                raise InputError(f"{name} is a balance option; tracking maps use "
                                 f"--x0, --y0, --alpha0")
        grids = {k: g for k, g in (("x0", _grid(x0_spec, "--x0")),
                                   ("y0", _grid(y0_spec, "--y0")),
                                   ("alpha0", _grid(alpha0_spec, "--alpha0"))) if g is not None}
        res = _run_study(roa_tracking, task, controller, **grids,
                         stop_at_goal=stop_at_goal, **kw)
        fig = figures.roa_tracking_figure
    if out is not None:
        _write(out, res, fig, f"roa_{task}")
    if as_json:
        click.echo(dumps(res["summary"]))
    else:
        _print_table(f"roa {task} / {controller}", res["summary"])


@cli.command()
@click.argument("task", type=click.Choice(STUDY_TASKS))
@click.option("--param", "params", multiple=True, metavar="NAME=LO:HI:N",
              help="grid axis: a gain (k3=2.5:3.9:15) or a true plant parameter (m=6:8:5); "
                   "also NAME=V or NAME=A,B,C")
@click.option("--runs-per-point", "--runs", "runs", type=int, default=100, show_default=True,
              help="random starts per grid point")
@click.option("--vary", multiple=True, metavar="KEY=LO:HI",
              help="uniform start range of a state key (x0 ... gamma_dot0); replaces the "
                   "task's default ranges")
@click.option("--tol", type=float, default=LEAN_TOLERANCE, show_default=True,
              help="balance: convergence tolerance on |beta(T) - pi/2| [rad]")
@_stop_option
@_common
def sweep(task, params, runs, vary, tol, stop_at_goal, controller, duration, sets, seed,
          dask_address, chunk_size, out, as_json, progress) -> None:
    """Success rate and time to goal of TASK over a grid of gains or plant parameters.

    Each grid point runs the same --runs-per-point random starts (drawn from --vary
    ranges, default per task). Without --param: a Monte Carlo estimate at the scenario's
    gains.
    """
    from .studies import figures, grids
    from .studies.sweep import sweep as run_sweep

    ov = _overrides(sets, None)
    if duration is not None and not (0 < duration < float("inf")):
        raise InputError(f"--duration must be a finite number > 0, got {duration!r}")
    if runs < 1:
        raise InputError(f"--runs-per-point must be >= 1, got {runs}")
    if not (tol > 0 and tol < 3.2):
        raise InputError(f"--tol must lie in (0, pi), got {tol!r}")
    grid: dict = {}
    try:
        for item in params:
            k, spec = grids.parse_assignment(item, "--param")
            if k in grid:
                raise ValueError(f"--param {k} given twice")
            grid[k] = grids.parse_grid(spec, f"--param {k}")
        vr: dict | None = None
        if vary:
            vr = {}
            for item in vary:
                k, spec = grids.parse_assignment(item, "--vary")
                vr[k] = grids.parse_interval(spec, f"--vary {k}")
    except ValueError as e:
        raise InputError(str(e)) from None
    res = _run_study(run_sweep, task, controller, grid, runs_per_point=runs, vary=vr,
                     duration=duration, tol=tol, overrides=ov, seed=seed, dask=dask_address,
                     chunk_size=chunk_size, progress=_progress_flag(progress),
                     stop_at_goal=stop_at_goal)
    if out is not None:
        _write(out, res, figures.sweep_figure, f"sweep_{task}")
    if as_json:
        s = dict(res["summary"])
        s["grid"] = _grid_rows(res)
        click.echo(dumps(s))
    else:
        _print_sweep(res)


def _grid_rows(res: dict) -> list[dict]:
    import numpy as np

    names = list(res["axes"])
    rows = []
    for idx in np.ndindex(res["success_rate"].shape):
        row = {k: float(res["axes"][k][i]) for k, i in zip(names, idx, strict=True)}
        for f in ("success_rate", "fell_rate", "time_to_goal_mean", "time_to_goal_median",
                  "max_lean_mean"):
            v = float(res[f][idx])
            row[f] = v if v == v else None
        rows.append(row)
    return rows


def _print_sweep(res: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    s = res["summary"]
    names = list(res["axes"])
    t = Table(title=f"sweep {s['task']} / {s['controller']}: {s['n_points']} points x "
                    f"{s['runs_per_point']} runs ({s['wall_time_s']:.1f} s, "
                    f"{s['trajectory_steps_per_s'] / 1e6:.1f} M steps/s)")
    for k in names:
        t.add_column(k, justify="right")
    for c in ("success", "fell", "mean t_goal [s]", "median t_goal [s]", "mean max|e| [rad]"):
        t.add_column(c, justify="right")

    def f(v, pct=False):
        if v is None:
            return "-"
        return f"{100 * v:.1f}%" if pct else f"{v:.3g}"

    for row in _grid_rows(res):
        t.add_row(*[f"{row[k]:.4g}" for k in names], f(row["success_rate"], True),
                  f(row["fell_rate"], True), f(row["time_to_goal_mean"]),
                  f(row["time_to_goal_median"]), f(row["max_lean_mean"]))
    con = Console()
    con.print(t)
    con.print(f"overall success {100 * s['success_rate_overall']:.1f}%; best "
              f"{json.dumps(s['best_point'])} at {100 * s['best_success_rate']:.1f}%")
