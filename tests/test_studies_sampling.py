"""gyrover.studies.sampling: the one start sampler (counter-based, independent of n, chunks)."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
from scipy import stats

import gyrover
from gyrover.scenario import STATE_KEYS, load_scenario
from gyrover.studies.sampling import draw_starts, uniform_box, uniforms

SRC = Path(gyrover.__file__).parent
DOCS_GEN = Path(__file__).resolve().parents[1] / "docs" / "gen"


def test_a_run_draws_the_same_numbers_however_many_runs_are_made():
    # counter-based: run i's draws depend on (seed, i, channel) only
    a, b = uniforms(11, 5, 3), uniforms(11, 40, 3)
    np.testing.assert_array_equal(a, b[:5])
    # channel first + c of a narrow draw is channel first + c of a wide one
    np.testing.assert_array_equal(uniforms(11, 5, 2, first=1), b[:5, 1:3])
    assert not np.array_equal(a, uniforms(12, 5, 3))


def test_draws_are_uniform_and_channels_independent():
    u = uniforms(3, 4000, 2)
    assert np.all((u > 0) & (u < 1))
    # a KS test at 1e-3 would fail a biased generator (e.g. u**1.1) on 4000 draws
    assert stats.kstest(u[:, 0], "uniform").pvalue > 1e-3
    assert stats.kstest(u[:, 0] ** 1.1, "uniform").pvalue < 1e-3
    assert abs(np.corrcoef(u[:, 0], u[:, 1])[0, 1]) < 0.05


def test_draw_starts_varies_only_the_given_keys_within_their_ranges():
    sc = load_scenario("line", "improved")
    s0 = draw_starts(sc.s0, STATE_KEYS, {"y0": (-1.0, 1.0), "alpha0": (0.2, 0.3)}, 300, 5)
    iy, ia = STATE_KEYS.index("y0"), STATE_KEYS.index("alpha0")
    assert np.all(np.abs(s0[:, iy]) <= 1.0) and np.ptp(s0[:, iy]) > 1.5
    assert np.all((s0[:, ia] >= 0.2) & (s0[:, ia] <= 0.3))
    other = [k for k in range(len(STATE_KEYS)) if k not in (iy, ia)]
    np.testing.assert_array_equal(s0[:, other], np.repeat(sc.s0[None, other], 300, 0))


def test_uniform_box_maps_channel_c_to_the_c_th_range():
    ranges = {"d": (1.0, 8.0), "b": (-np.pi, np.pi), "zero": (0.0, 0.0), "lean": (-0.1, 0.1)}
    box = uniform_box(2024, 50, ranges, first=3)
    u = uniforms(2024, 50, 4, first=3)
    assert list(box) == list(ranges)
    for c, (k, (lo, hi)) in enumerate(ranges.items()):
        np.testing.assert_array_equal(box[k], lo + (hi - lo) * u[:, c])
    np.testing.assert_array_equal(box["zero"], 0.0)
    # the same numbers draw_starts puts into a start's keys
    sc = load_scenario("line", "improved")
    vary = {"y0": (-1.0, 1.0), "alpha0": (0.2, 0.3)}
    s0 = draw_starts(sc.s0, STATE_KEYS, vary, 20, 9)
    box = uniform_box(9, 20, vary)
    for k in vary:
        np.testing.assert_array_equal(s0[:, STATE_KEYS.index(k)], box[k])


def _random_calls(text: str, where: str) -> list[str]:
    """Uses of numpy's or the standard library's generators in ``text``."""
    out = []
    for node in ast.walk(ast.parse(text, filename=where)):
        if isinstance(node, ast.Attribute) and node.attr in ("default_rng", "random", "rand",
                                                               "uniform", "RandomState"):
            base = node.value
            name = base.id if isinstance(base, ast.Name) else getattr(base, "attr", "")
            if name in ("np", "numpy", "random"):
                out.append(f"{where}:{node.lineno}: {name}.{node.attr}")
        elif isinstance(node, ast.ImportFrom) and node.module in ("random", "numpy.random"):
            out.append(f"{where}:{node.lineno}: from {node.module}")
    return out


def test_the_studies_and_the_report_draw_only_through_the_one_sampler():
    files = [p for d in ("studies", "report") for p in (SRC / d).rglob("*.py")]
    bad = [c for p in files if p.name != "sampling.py"
           for c in _random_calls(p.read_text(), str(p.relative_to(SRC)))]
    # the docs' generators too (their starts and model mismatches)
    bad += [c for p in sorted(DOCS_GEN.glob("*.py"))
            for c in _random_calls(p.read_text(), f"docs/gen/{p.name}")]
    assert not bad, "\n".join(bad)
    # and the scan sees what it looks for
    assert _random_calls("import numpy as np\nrng = np.random.default_rng(1)\n", "probe")
    assert _random_calls("from numpy.random import default_rng\n", "probe")
    assert _random_calls("import numpy as np\nx = np.random.uniform(0, 1, 3)\n", "probe")
