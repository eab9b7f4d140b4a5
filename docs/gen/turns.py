"""Generated blocks of the turn-round study (issue 15): docs/line-turns.md and the totals in
docs/controllers.md, from :mod:`gyrover.studies.turns` (9 offsets x 24 headings, both laws).

``table`` also writes docs/line-turns.svg (fixed hash salt: the same bytes on every run).
"""

from __future__ import annotations

from functools import cache

from gyrover.studies import turns as ts

from .markers import ROOT

__all__ = ["GENERATED", "table", "totals"]

GENERATED = ("table", "totals")


@cache
def _study() -> ts.TurnStudy:
    return ts.turn_study()


def table() -> str:
    """The study in words, the table per offset and law, and the figure (written here)."""
    st = _study()
    ts.save_svg(st, ROOT / "docs" / "line-turns.svg")
    return ts.document(st, "line-turns.svg")


def totals() -> str:
    """The two "all" rows of the table, for docs/controllers.md."""
    return ts.totals_markdown(_study())
