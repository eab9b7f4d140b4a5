"""Command line: ``gyrover plot RUN_DIR``, ``gyrover animate RUN_DIR``, ``gyrover run --plot``.

Registered on the main group by :func:`gyrover.cli._register_extensions`. A missing or
unreadable run directory prints one line on stderr and exits with status 2.
"""

from __future__ import annotations

from pathlib import Path

import click

from .cli import InputError, cli

__all__ = ["plot", "animate"]


def _fail(e: Exception) -> InputError:
    return InputError(str(e))


@cli.command()
@click.argument("run_dir", type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), help="output directory (default RUN_DIR)")
def plot(run_dir: Path, out: Path | None) -> None:
    """Lean, rates, torques and path of a run directory: quicklook.png and quicklook.svg."""
    from .quicklook import RunDirError, plot_run

    try:
        paths = plot_run(run_dir, out)
    except RunDirError as e:
        raise _fail(e) from None
    for p in paths:
        click.echo(str(p))


@cli.command()
@click.argument("run_dir", type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), help="output directory (default RUN_DIR)")
@click.option("--format", "fmt", type=click.Choice(["auto", "mp4", "gif"]), default="auto",
              show_default=True, help="auto: MP4 if ffmpeg is available, else GIF")
@click.option("--fps", type=click.FloatRange(min=1, max=120), default=20.0, show_default=True,
              help="frames per second of the video")
@click.option("--max-frames", type=click.IntRange(min=2), default=300, show_default=True,
              help="at most this many frames (the run is resampled)")
@click.option("--no-html", is_flag=True, help="skip the self-contained HTML replay")
def animate(run_dir: Path, out: Path | None, fmt: str, fps: float, max_frames: int,
            no_html: bool) -> None:
    """Animated 3-D view of the wheel (animation.mp4 or .gif) and replay.html."""
    from .quicklook import RunDirError, animate_run, html_replay

    try:
        paths = [animate_run(run_dir, out, fps=fps, max_frames=max_frames, fmt=fmt)]
        if not no_html:
            paths.append(html_replay(run_dir, out))
    except (RunDirError, ValueError) as e:  # ValueError: e.g. MP4 asked, no ffmpeg
        raise _fail(e) from None
    for p in paths:
        click.echo(str(p))


def _add_plot_to_run() -> None:
    """``gyrover run ... --plot``: after the run, the quick-look figure in the --out dir."""
    cmd = cli.commands["run"]
    if any(p.name == "plot" for p in cmd.params):
        return
    cmd.params.append(click.Option(["--plot"], is_flag=True,
                                   help="also write quicklook.png/.svg into --out"))
    inner = cmd.callback

    def callback(*args, plot: bool = False, **kwargs):
        if plot and kwargs.get("out") is None:
            raise InputError("--plot needs --out DIR (the figure goes next to the run's files)")
        inner(*args, **kwargs)
        if plot:
            from .quicklook import RunDirError, plot_run

            try:
                for p in plot_run(kwargs["out"]):
                    click.echo(str(p), err=True)
            except RunDirError as e:
                raise _fail(e) from None

    cmd.callback = callback


_add_plot_to_run()
