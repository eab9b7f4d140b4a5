"""``gyrover reproduce``: every section of the report, run in order, written as one document.

The sections are :mod:`gyrover.report.experiments` (Sec. 7), :mod:`gyrover.report.roa`
(regions of attraction), the LQR comparison of :mod:`gyrover.interop.compare` and, unless
``quick``, the full robot's (:mod:`gyrover.full.compare`).
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

from .document import Report
from .experiments import (
    REALISM_CONTROLLERS,
    balance_section,
    realism_section,
    robustness_section,
    route_section,
    run,
    tracking_section,
    turn_section,
)
from .roa import roa_section

__all__ = ["INTRO", "reproduce", "warm_engines"]


def _progress(total: int, description: str):
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    p = Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                 TextColumn("{task.completed}/{task.total}"), TimeElapsedColumn(),
                 transient=False)
    return p, p.add_task(description, total=total)



def _warm_one(task: str, controller: str, realism: str) -> None:
    run(task, controller, duration=0.002, realism=realism)


def warm_engines(combos: list[tuple[str, str, str]], processes: int | None = None) -> None:
    """Compile the engines of ``combos`` (task, controller, realism) in parallel processes;
    they land in the on-disk JIT cache, so the runs that follow only load them."""
    import os
    from concurrent.futures import ProcessPoolExecutor

    processes = processes or min(len(combos), os.cpu_count() or 1)
    if processes <= 1:
        for c in combos:
            _warm_one(*c)
        return
    with ProcessPoolExecutor(processes) as ex:
        list(ex.map(_warm_one, *zip(*combos, strict=True)))


INTRO = """
Reproduction of Ou & Xu, "Gyroscopically Stabilized Robot: Balance and Tracking", with the
`gyrover` package. Every figure below is simulated from the model of Sec. 3 as derived
independently (Kane's method) and with the corrections listed in `docs/errata.md`.
Default parameters: m = 7 kg, R = 0.17 m, thin disk (I_x = m R^2/4, I_z = 2 I_x), g = 9.81.
The paper publishes no numbers for its robot: these are representative, not measured. m and R
are round figures for the third-generation Gyrover of the authors' other publications (a
wheel of about 34 cm diameter, about 7 kg); the inertias are the thin disk's that the
paper's printed model assumes; g is standard gravity. The Sec. 7 friction coefficients of
eq. (29) are the paper's own; the other hardware figures are listed with their sources in
`docs/hardware.md`.
Regenerate with `make demo` (or `gyrover reproduce --out report`).
"""


def reproduce(out: Path, quick: bool = False) -> Path:
    """Run every experiment and write ``report.md`` and ``report.html`` into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    report = Report("Gyrover: balance and tracking, reproduced", INTRO)
    from ..interop.compare import lqr_section

    sections = [(balance_section, 3), (partial(tracking_section, "position"), 3),
                (partial(tracking_section, "line"), 3), (turn_section, 1), (route_section, 1),
                (realism_section, 3), (robustness_section, 3), (roa_section, 3),
                (lqr_section, 1)]
    if not quick:  # the full robot compiles an engine per law and loop (minutes, once)
        from ..full.compare import full_robot_section

        sections.append((full_robot_section, 2))
    combos = [("balance", "paper", "ideal"), ("route", "improved", "ideal"),
              ("balance", "lqr", "ideal"), ("balance", "lqr", "paper")]
    for t, names in REALISM_CONTROLLERS.items():
        combos += [(t, n, r) for n in names for r in ("ideal", "paper")]
    progress, task = _progress(sum(k for _, k in sections), "reproducing Sec. 7")
    with progress:
        progress.console.print("compiling the simulation engines (cached after the first run)")
        warm_engines(combos)
        for fn, _ in sections:
            report.add(fn(out, quick=quick, progress=lambda: progress.advance(task)))
    return report.write(out)
