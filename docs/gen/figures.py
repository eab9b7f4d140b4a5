"""Reproducible SVG figures for the docs (docs/figures/*.svg).

matplotlib writes random element ids and a date into an SVG by default; a fixed
``svg.hashsalt`` and ``metadata={"Date": None}`` make a re-run write the same bytes.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .markers import ROOT  # noqa: E402

FIGURES = ROOT / "docs" / "figures"
STYLE = {"svg.hashsalt": "gyrover-docs", "svg.fonttype": "path", "figure.dpi": 100,
         "font.size": 9}


def new_figure(w: float = 6.0, h: float = 3.5):
    """A figure and axes with the docs' fixed style."""
    with plt.rc_context(STYLE):
        return plt.subplots(figsize=(w, h))


def save_svg(fig, name: str) -> str:
    """Write ``fig`` to docs/figures/NAME.svg, deterministically; the doc-relative path."""
    FIGURES.mkdir(parents=True, exist_ok=True)
    path: Path = FIGURES / f"{name}.svg"
    with plt.rc_context(STYLE):
        fig.savefig(path, format="svg", metadata={"Date": None})
    plt.close(fig)
    return f"figures/{name}.svg"
