"""Turn-round study of the improved line law (issue 15): starts heading every way.

Starts abeam of the line's first point P1, at signed offsets up to 1 m on both sides, with
headings all round the compass; each is run with the improved line law as it was before
issue 15 (``turn_planning = false``) and with planned turns (the default). Reported per
start: the worst cross-track error once the robot has covered a fifth of the line (the
along-track coordinate from P1 has reached ``L / 5``), up to the time it first reaches
the end point P2, and that time. Ideal sensing, 1 ms control, the compiled batch engine.

The table and figure of ``docs/line-turns.md`` and the totals in ``docs/controllers.md``
are generated blocks of ``make docs`` (``python -m docs.gen line_turns.table
controllers.turn_totals``, see :mod:`docs.gen.turns`); a study of other starts or gains
runs from the command line::

    python -m gyrover.studies.turns --quick --set join_band=0.3

``--robot full`` runs the same starts on the full robot (:func:`run_starts_full`; 30 s runs,
about ten times slower than the disk's), e.g. ``--robot full --offsets 5 --headings 8``.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..engine.spec import COLUMNS
from ..model import SA, SB, SG, STATE_NAMES, SX, SY
from ..scenario import load_scenario
from ..sim import simulate_batch
from ..tasks import GOAL_TOLERANCE
from .batch import batch_kwargs

__all__ = ["TurnStudy", "turn_starts", "worst_after_fifth", "join_along", "turn_study",
           "table_markdown", "totals_markdown", "document", "figure", "save_svg", "run_starts",
           "run_starts_full", "write", "main", "LAWS", "OFFSETS", "N_HEADINGS", "CRITERION"]

#: The two laws compared: label -> value of ``turn_planning``.
LAWS: dict[str, bool] = {"before issue 15": False, "planned turns": True}
#: Signed start offsets [m] (positive: left of the line, looking from P1 to P2).
OFFSETS: tuple[float, ...] = (-1.0, -0.75, -0.5, -0.25, 0.0, 0.25, 0.5, 0.75, 1.0)
#: Headings per offset, evenly spaced over 360 degrees.
N_HEADINGS = 24
#: The "Done when" bound on the cross-track error after a fifth of the line [m].
CRITERION = 0.15
#: The issue's line: from the origin to (0, -4).
LINE = (0.0, -4.0)


@dataclass(frozen=True)
class TurnStudy:
    """Result of :func:`turn_study`; arrays have shape (n_laws, n_offsets, n_headings)."""

    line: tuple[float, float]  #: P2 (P1 is the origin)
    offsets: np.ndarray  #: signed start offsets [m]
    headings: np.ndarray  #: start headings relative to the line's direction [rad]
    laws: tuple[str, ...]  #: labels of :data:`LAWS`
    worst: np.ndarray  #: worst |cross-track| after a fifth of the line, until P2 [m]
    time_to_goal: np.ndarray  #: first time within goal_tolerance of P2 [s] (nan: never)
    fell: np.ndarray  #: fell before the end of the run
    max_lean: np.ndarray  #: largest |beta - pi/2| [rad]
    join_along: np.ndarray | None = None  #: :func:`join_along` [m]


def turn_starts(offsets, n_headings: int, line=LINE) -> tuple[np.ndarray, np.ndarray]:
    """Starts abeam of P1 = origin for the line to ``line``: (s0 (n_off * n_head, 8),
    headings (n_head,) relative to the line's direction). Upright, at rest."""
    phi = math.atan2(line[1], line[0])
    left = np.array([-math.sin(phi), math.cos(phi)])
    heads = np.arange(n_headings) * (2.0 * math.pi / n_headings)
    s0 = np.zeros((len(offsets) * n_headings, len(STATE_NAMES)))
    k = 0
    for o in offsets:
        for h in heads:
            s0[k, SX], s0[k, SY] = o * left
            s0[k, SA] = phi + h
            s0[k, SB] = 0.5 * math.pi
            k += 1
    return s0, heads


def worst_after_fifth(t: np.ndarray, xy: np.ndarray, time_to_goal: np.ndarray,
                      line=LINE) -> np.ndarray:
    """Worst |cross-track| [m] per run once the along-track coordinate from P1 has reached
    a fifth of the line, up to ``time_to_goal`` (the whole record if never reached).

    ``t`` (T,), ``xy`` (T, N, 2) contact-point positions, ``time_to_goal`` (N,). A run that
    never covers a fifth of the line gets ``inf``.
    """
    L = math.hypot(*line)
    c, s = line[0] / L, line[1] / L
    along = xy[..., 0] * c + xy[..., 1] * s
    lat = -xy[..., 0] * s + xy[..., 1] * c
    out = np.full(xy.shape[1], np.inf)
    for i in range(xy.shape[1]):
        end = time_to_goal[i] if np.isfinite(time_to_goal[i]) else np.inf
        covered = along[:, i] >= L / 5.0
        if not covered.any():
            continue
        k = int(np.argmax(covered))
        m = (np.arange(len(t)) >= k) & (t <= end)
        out[i] = float(np.abs(lat[m, i]).max()) if m.any() else float(abs(lat[k, i]))
    return out


def join_along(t: np.ndarray, xy: np.ndarray, time_to_goal: np.ndarray,
               line=LINE) -> np.ndarray:
    """Along-track coordinate from P1 [m] of the last sample, up to ``time_to_goal`` (the
    whole record if never reached), more than :data:`CRITERION` off the line: the shortest
    "fifth of the line" a run would pass with (``-inf`` if it never leaves the band).

    ``t`` (T,), ``xy`` (T, N, 2), ``time_to_goal`` (N,), as :func:`worst_after_fifth`.
    """
    L = math.hypot(*line)
    c, s = line[0] / L, line[1] / L
    along = xy[..., 0] * c + xy[..., 1] * s
    off = np.abs(-xy[..., 0] * s + xy[..., 1] * c) > CRITERION
    end = np.where(np.isfinite(time_to_goal), time_to_goal, np.inf)
    m = off & (t[:, None] <= end[None, :])
    return np.where(m.any(0), np.where(m, along, -np.inf).max(0), -np.inf)


def run_starts(s0: np.ndarray, line=LINE, duration: float = 40.0,
               record_period: float = 0.01, gains: dict | None = None) -> dict:
    """Run the starts ``s0`` (N, 8) on the line from the origin to ``line`` with both laws
    of :data:`LAWS` in one batch (numba engine, ideal sensing, 1 ms control).

    Returns arrays of shape (n_laws, N): ``worst`` (:func:`worst_after_fifth`),
    ``time_to_goal``, ``fell`` and ``max_lean``. ``gains``: further gains of the improved
    line law, applied to both laws.
    """
    sc = load_scenario("line", "improved", overrides={
        "line_x2": float(line[0]), "line_y2": float(line[1]), "control_period": 1e-3,
        "duration": duration, "realism": "ideal", **(gains or {})})
    kw = batch_kwargs(sc)  # the one scenario -> engine mapping
    gv = np.array([sc.controller.gain_vector(sc.gains.model_copy(update={"turn_planning": on}))
                   for on in LAWS.values()])
    s0 = np.atleast_2d(np.asarray(s0, dtype=float))
    nl, n = len(LAWS), len(s0)
    kw["gains"] = np.repeat(gv, n, axis=0)
    r = simulate_batch(sc.controller, np.tile(s0, (nl, 1)), engine="numba",
                       record_period=record_period, stop_at_goal=True, **kw)
    xy = r.trajectory[:, :, [COLUMNS.index("x"), COLUMNS.index("y")]]
    w = worst_after_fifth(r.t, xy, r.time_to_goal, line)
    j = join_along(r.t, xy, r.time_to_goal, line)
    return {"worst": w.reshape(nl, n), "time_to_goal": r.time_to_goal.reshape(nl, n),
            "fell": r.fell.reshape(nl, n), "max_lean": r.max_abs_lean_error.reshape(nl, n),
            "join_along": j.reshape(nl, n)}


def run_starts_full(s0: np.ndarray, line=LINE, duration: float = 20.0,
                    record_period: float = 0.01, gains: dict | None = None) -> dict:
    """:func:`run_starts` on the full robot (``--robot full``: wheel, mechanism and
    flywheel, the disk laws through the default inner loop, ``inner_loop = model``; see
    docs/full-robot.md). Ideal sensing, 1 ms control, the compiled engine, one batch.

    ``s0`` (N, 8) are the disk's starts (:func:`turn_starts`): each becomes the full
    robot's start through the scenario keys ``x0 y0 alpha0 beta0``. The runs last
    ``duration`` (they are not stopped at P2: the full robot is about ten times slower
    than the disk, so keep the set small). Returns arrays of shape (n_laws, N): ``worst``,
    ``time_to_goal``, ``fell`` (ended early: fall, slip, lift-off, tilt limits) and
    ``max_lean``.
    """
    from ..full.robot import build_full_robot
    from ..full.run import COLUMNS as FULL_COLUMNS
    from ..full.run import load_full_scenario, simulate_full

    s0 = np.atleast_2d(np.asarray(s0, dtype=float))
    base = {"line_x2": float(line[0]), "line_y2": float(line[1]), "control_period": 1e-3,
            "duration": duration, "realism": "ideal", **(gains or {})}
    scs = [load_full_scenario("line", "improved", overrides={
        **base, "x0": float(s[SX]), "y0": float(s[SY]), "alpha0": float(s[SA]),
        "beta0": float(s[SB])}) for s in s0]
    sc = scs[0]
    f = sc.full
    rb = build_full_robot(f.params, f.onboard, kind=sc.controller.plant, h_comp=f.h_comp,
                          K=f.K, gamma_ref=float(sc.s0[SG]), period=sc.sim.control_period,
                          schedule=f.schedule, realism=f.realism, sensors=f.sensors)
    gv = np.array([sc.controller.gain_vector(sc.gains.model_copy(update={"turn_planning": on}))
                   for on in LAWS.values()])
    nl, n = len(LAWS), len(s0)
    full_s0 = np.array([c.s0 for c in scs])
    r = simulate_full(sc.controller, rb, np.tile(full_s0, (nl, 1)),
                      ctrl_params=sc.params.as_array(), gains=np.repeat(gv, n, axis=0),
                      ref=sc.ref, duration=duration, control_period=sc.sim.control_period,
                      max_step=sc.sim.max_step, beta_min=sc.sim.beta_min,
                      record_period=record_period, distance=sc.task.distance,
                      goal_tolerance=GOAL_TOLERANCE)
    ix, iy = FULL_COLUMNS.index("x"), FULL_COLUMNS.index("y")
    t = r.trajectory[:, 0, 0]
    xy = r.trajectory[:, :, [ix, iy]].copy()
    for i in range(xy.shape[1]):  # rows past a run's end are not its own
        xy[r.n_rows[i]:, i] = xy[r.n_rows[i] - 1, i]
    w = worst_after_fifth(t, xy, r.time_to_goal, line)
    j = join_along(t, xy, r.time_to_goal, line)
    return {"worst": w.reshape(nl, n), "time_to_goal": r.time_to_goal.reshape(nl, n),
            "fell": r.ended_early.reshape(nl, n),
            "max_lean": r.max_abs_lean_error.reshape(nl, n), "join_along": j.reshape(nl, n)}


def turn_study(offsets=OFFSETS, n_headings: int = N_HEADINGS, line=LINE,
               duration: float = 40.0, record_period: float = 0.01,
               gains: dict | None = None, robot: str = "disk") -> TurnStudy:
    """The study: :func:`run_starts` (``robot = "disk"``) or :func:`run_starts_full`
    (``"full"``) on :func:`turn_starts`, one batch per offset."""
    if robot not in ("disk", "full"):
        raise ValueError(f"robot must be 'disk' or 'full', got {robot!r}")
    run = run_starts if robot == "disk" else run_starts_full
    nl, no = len(LAWS), len(offsets)
    shape = (nl, no, n_headings)
    out = {"worst": np.empty(shape), "time_to_goal": np.empty(shape),
           "fell": np.empty(shape, dtype=bool), "max_lean": np.empty(shape),
           "join_along": np.empty(shape)}
    heads = turn_starts([0.0], n_headings, line)[1]
    for j, o in enumerate(offsets):
        r = run(turn_starts([o], n_headings, line)[0], line, duration, record_period, gains)
        for k, v in r.items():
            out[k][:, j] = v
    return TurnStudy(tuple(float(v) for v in line), np.asarray(offsets, float), heads,
                     tuple(LAWS), out["worst"], out["time_to_goal"], out["fell"],
                     out["max_lean"], out["join_along"])


def _f(x: float, nd: int = 3) -> str:
    return "—" if not np.isfinite(x) else f"{x:.{nd}f}"


def table_markdown(st: TurnStudy) -> str:
    """The study as a Markdown table: per offset and law, the worst cross-track error after
    a fifth of the line (and the heading of that start), the runs within the criterion and
    the time to the end."""
    head = ("| offset [m] | law | worst cross-track after L/5 [m] | at heading [deg] | "
            f"runs within {CRITERION:g} m | reached P2 | time to P2 median [s] | max [s] |")
    out = [head, "|---|---|---|---|---|---|---|---|"]
    nh = len(st.headings)
    for j, o in enumerate(st.offsets):
        for k, law in enumerate(st.laws):
            w, t = st.worst[k, j], st.time_to_goal[k, j]
            i = int(np.argmax(np.where(np.isfinite(w), w, np.inf)))
            ok = int(np.sum((w <= CRITERION) & ~st.fell[k, j]))
            out.append(f"| {o:+.2f} | {law} | {_f(w[i])} | {math.degrees(st.headings[i]):.0f} | "
                       f"{ok}/{nh} | {int(np.sum(np.isfinite(t)))}/{nh} | "
                       f"{_f(float(np.nanmedian(t)) if np.isfinite(t).any() else np.nan, 2)} | "
                       f"{_f(float(np.nanmax(t)) if np.isfinite(t).any() else np.nan, 2)} |")
    for k, law in enumerate(st.laws):
        w, t = st.worst[k], st.time_to_goal[k]
        out.append(f"| all | **{law}** | **{_f(float(np.max(w)))}** | | "
                   f"**{int(np.sum((w <= CRITERION) & ~st.fell[k]))}/{w.size}** | "
                   f"{int(np.sum(np.isfinite(t)))}/{t.size} | "
                   f"{_f(float(np.nanmedian(t)), 2)} | {_f(float(np.nanmax(t)), 2)} |")
    return "\n".join(out)


def _num(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def summary(st: TurnStudy) -> dict:
    """Totals per law (JSON-able: ``None`` for a time that no run reached)."""
    out = {}
    for k, law in enumerate(st.laws):
        w, t = st.worst[k], st.time_to_goal[k]
        reached = np.isfinite(t)
        out[law] = {"runs": int(w.size), "worst_after_fifth": _num(np.max(w)),
                    "within_criterion": int(np.sum((w <= CRITERION) & ~st.fell[k])),
                    "fell": int(st.fell[k].sum()), "reached": int(reached.sum()),
                    "time_to_goal_median": _num(np.median(t[reached])) if reached.any()
                    else None,
                    "time_to_goal_max": _num(np.max(t[reached])) if reached.any() else None,
                    "max_lean": float(np.max(st.max_lean[k]))}
        if st.join_along is not None:  # the shortest fifth of the line all runs pass with
            out[law]["join_along_max"] = max(0.0, float(np.max(st.join_along[k])))
    return out


def figure(st: TurnStudy):
    """Worst cross-track error after a fifth of the line (top) and time to P2 (bottom)
    against the start heading, one curve per offset, one column per law."""
    import matplotlib.pyplot as plt

    from . import figures  # noqa: F401  (Agg backend and the project's style)

    nl = len(st.laws)
    fig, axes = plt.subplots(2, nl, figsize=(4.2 * nl, 6.0), sharex=True, sharey="row",
                             layout="constrained")
    deg = np.degrees(st.headings)
    cmap = plt.get_cmap("coolwarm")
    for k, law in enumerate(st.laws):
        for j, o in enumerate(st.offsets):
            col = cmap(0.5 + 0.5 * o / max(1e-9, float(np.max(np.abs(st.offsets)))))
            axes[0, k].plot(deg, st.worst[k, j], "-o", ms=2.5, lw=1.0, color=col,
                            label=f"{o:+.2f} m")
            axes[1, k].plot(deg, st.time_to_goal[k, j], "-o", ms=2.5, lw=1.0, color=col)
        axes[0, k].axhline(CRITERION, color="k", ls="--", lw=0.8)
        axes[0, k].set_title(law)
        axes[1, k].set_xlabel("start heading relative to the line [deg]")
        axes[1, k].set_xticks(np.arange(0, 361, 90))
    axes[0, 0].set_ylabel("worst cross-track after L/5 [m]")
    axes[1, 0].set_ylabel("time to P2 [s]")
    axes[0, -1].legend(title="start offset", fontsize=7, ncol=2, loc="upper right")
    fig.suptitle(f"Line from the origin to ({st.line[0]:g}, {st.line[1]:g}): starts abeam of "
                 f"P1 (dashed: {CRITERION:g} m)")
    return fig


def save_svg(st: TurnStudy, path: str | Path) -> Path:
    """Write :func:`figure` as an SVG that is byte-for-byte the same on every run (fixed
    hash salt, no date). Returns the path."""
    import matplotlib
    import matplotlib.pyplot as plt

    fig = figure(st)
    path = Path(path)
    with matplotlib.rc_context({"svg.hashsalt": "gyrover-turn-study", "svg.fonttype": "none"}):
        fig.savefig(path, format="svg", bbox_inches="tight", metadata={"Date": None})
    plt.close(fig)
    return path


def totals_markdown(st: TurnStudy) -> str:
    """The two "all" rows of :func:`table_markdown`, with its header."""
    rows = table_markdown(st).split("\n")
    return "\n".join(rows[:2] + rows[-len(st.laws):])


def document(st: TurnStudy, svg: str = "line-turns.svg") -> str:
    """The study in words, its table and the figure ``svg`` (the body of
    ``docs/line-turns.md``)."""
    return (
        f"Line from the origin to ({st.line[0]:g}, {st.line[1]:g}) m; starts abeam of P1 at "
        f"the signed offsets below (positive: left of the line), {len(st.headings)} headings "
        "evenly over 360 degrees, upright and at rest. Ideal sensing, 1 ms control, 40 s "
        f"runs ended at P2 (goal_tolerance = {GOAL_TOLERANCE:g} m). \"Worst cross-track after "
        "L/5\": the largest distance to the line once the along-track coordinate has reached "
        "a fifth of the line, up to the first arrival at P2. Criterion of issue 15: at most "
        f"{CRITERION:g} m.\n\n" + table_markdown(st) + f"\n\n![turn study]({svg})")


def write(st: TurnStudy, out: str | Path) -> tuple[Path, Path]:
    """Write ``line-turns.md`` (:func:`document`) and ``line-turns.svg`` into ``out``.
    Returns the two paths. (The docs' copy is a generated block of ``make docs``.)"""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    md = out / "line-turns.md"
    md.write_text("# Turn-round study of the improved line law (issue 15)\n\n"
                  + document(st) + "\n")
    return md, save_svg(st, out / "line-turns.svg")


def _gains(sets: list[str]) -> dict | str:
    """Gains from ``KEY=VALUE`` items, validated by the line law's gain model; a one-line
    message (str) for bad input."""
    from pydantic import ValidationError

    from ..control.line import ImprovedLineGains
    from ..scenario import ScenarioError, _number, _switch

    out: dict = {}
    try:
        for item in sets:
            k, sep, v = item.partition("=")
            k = k.strip()
            if not sep or k not in ImprovedLineGains.model_fields or k == "turn_planning":
                return f"expected GAIN=VALUE with a gain of line/improved, got {item!r}"
            out[k] = (_switch if ImprovedLineGains.model_fields[k].annotation is bool
                      else _number)(k, v)
        ImprovedLineGains(**out)
    except ScenarioError as e:
        return str(e)
    except ValidationError as e:
        err = e.errors()[0]
        return f"{'.'.join(map(str, err['loc'])) or 'gains'}: {err['msg']}"
    return out


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line on stderr, exit status 2
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(2)


def main(argv: list[str] | None = None) -> int:
    """``python -m gyrover.studies.turns [--out DIR] [--quick] [--offsets N] [--headings N]
    [--robot disk|full] [--line X2,Y2] [--set GAIN=VALUE ...]``; returns the exit status
    (2 for bad input)."""
    import json

    ap = _Parser(prog="python -m gyrover.studies.turns", description=__doc__
                                 .split("\n\n")[0])
    ap.add_argument("--out", type=Path, help="write line-turns.md and line-turns.svg here")
    ap.add_argument("--quick", action="store_true", help="3 offsets, 8 headings")
    ap.add_argument("--offsets", type=int, metavar="N",
                    help=f"N offsets evenly in [-1, 1] m (default: {len(OFFSETS)} of them)")
    ap.add_argument("--headings", type=int, metavar="N",
                    help=f"N headings over 360 degrees (default {N_HEADINGS})")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="a gain of the improved line law, for both laws (e.g. join_band=0.3)")
    ap.add_argument("--robot", choices=("disk", "full"), default="disk",
                    help="disk: the paper's model (default); full: wheel, mechanism and "
                         "flywheel, 30 s runs not stopped at P2 (about ten times slower)")
    ap.add_argument("--line", metavar="X2,Y2", help="end point of the line from the origin "
                    f"(default {LINE[0]:g},{LINE[1]:g})")
    try:
        a = ap.parse_args(argv)
    except SystemExit as e:  # --help (0), or the one-line message of _Parser.error (2)
        return int(e.code or 0)
    try:
        line = LINE if a.line is None else tuple(float(v) for v in a.line.split(","))
        if len(line) != 2 or not all(map(math.isfinite, line)) or math.hypot(*line) == 0:
            raise ValueError
    except ValueError:
        print(f"error: --line: expected two finite numbers X2,Y2, not both 0, got {a.line!r}",
              file=sys.stderr)
        return 2
    for name, n in (("--offsets", a.offsets), ("--headings", a.headings)):
        if n is not None and n < 1:
            print(f"error: {name}: expected a positive count, got {n}", file=sys.stderr)
            return 2
    gains = _gains(a.sets)
    if isinstance(gains, str):
        print(f"error: --set: {gains}", file=sys.stderr)
        return 2
    offsets = OFFSETS if a.offsets is None else tuple(np.linspace(-1.0, 1.0, a.offsets)
                                                      if a.offsets > 1 else [1.0])
    heads = N_HEADINGS if a.headings is None else a.headings
    if a.quick:
        offsets, heads = (-1.0, 0.0, 1.0), 8
    if a.out is not None:  # before the runs: a bad --out fails at once
        try:
            a.out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            print(f"error: cannot write to {a.out}: {e.strerror or e}", file=sys.stderr)
            return 2
    st = turn_study(offsets, heads, line, duration=40.0 if a.robot == "disk" else 30.0,
                    gains=gains, robot=a.robot)
    print(table_markdown(st))
    print(json.dumps(summary(st), indent=1, allow_nan=False))
    if a.out is not None:
        try:
            paths = write(st, a.out)
        except OSError as e:
            print(f"error: cannot write to {a.out}: {e.strerror or e}", file=sys.stderr)
            return 2
        print("wrote", *(str(p) for p in paths))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
